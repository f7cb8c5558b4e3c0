"""The service revision: one counter raised in the transaction of every change that processes
cache (bridge records, registered and active models), so every process can follow the database.
"""

from __future__ import annotations

from sqlalchemy import Connection, select, update
from sqlalchemy.orm import Session

from app.orm import ServiceRevisionRow

_BUMP = update(ServiceRevisionRow).where(ServiceRevisionRow.id == 1).values(
    value=ServiceRevisionRow.value + 1)
_CURRENT = select(ServiceRevisionRow.value).where(ServiceRevisionRow.id == 1)


def bump(session: Session | Connection) -> None:
    """Raise the revision inside the caller's transaction (commits with the change; on
    PostgreSQL the row lock orders concurrent changes)."""
    session.execute(_BUMP)


def current(session: Session | Connection) -> int:
    """The revision as committed."""
    return int(session.execute(_CURRENT).scalar_one())
