"""Bridge rows (``bridges`` table)."""

from __future__ import annotations

from sqlalchemy import Connection, select
from sqlalchemy.orm import Session

from app.orm import BridgeRow


def all_rows(session: Session) -> list[BridgeRow]:
    """Every stored bridge."""
    return list(session.scalars(select(BridgeRow)))


def active_versions(db: Session | Connection) -> list[tuple[str, str | None]]:
    """``(bridge id, active model version or None)`` of every bridge, by id."""
    rows = db.execute(
        select(BridgeRow.id, BridgeRow.active_model_version).order_by(BridgeRow.id))
    return [(bridge_id, version) for bridge_id, version in rows]


def get(session: Session, bridge_id: str) -> BridgeRow | None:
    """The bridge ``bridge_id``, ``None`` if unknown."""
    return session.get(BridgeRow, bridge_id)


def add(session: Session, row: BridgeRow) -> None:
    """Insert ``row`` (flushed, not committed)."""
    session.add(row)
    session.flush()
