"""Drift alert and state adoption rows (``alerts``, ``state_adoptions`` tables).

The learnt state itself (epochs, drift tests, posterior sums) is stored by
:class:`app.monitoring.monitor.Monitor`.
"""

from __future__ import annotations

from typing import Literal

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.orm import AlertRow, StateAdoptionRow


def open_alert_count(session: Session, bridge_id: str) -> int:
    """How many alerts of a bridge are not acknowledged."""
    return session.scalar(select(func.count()).select_from(AlertRow).where(
        AlertRow.bridge_id == bridge_id, AlertRow.acknowledged_at.is_(None))) or 0


def adoptions(session: Session, bridge_id: str) -> list[StateAdoptionRow]:
    """Every state adoption of a bridge, newest first."""
    return list(session.scalars(select(StateAdoptionRow).where(
        StateAdoptionRow.bridge_id == bridge_id).order_by(StateAdoptionRow.adopted_at.desc())))


def add_adoption(session: Session, row: StateAdoptionRow) -> None:
    """Insert ``row`` (flushed, not committed)."""
    session.add(row)
    session.flush()


def alerts(session: Session, bridge_id: str,
           status: Literal["open", "acknowledged"] | None) -> list[AlertRow]:
    """Alerts of a bridge, newest first, optionally only open or acknowledged ones."""
    stmt = select(AlertRow).where(AlertRow.bridge_id == bridge_id)
    if status == "open":
        stmt = stmt.where(AlertRow.acknowledged_at.is_(None))
    elif status == "acknowledged":
        stmt = stmt.where(AlertRow.acknowledged_at.is_not(None))
    return list(session.scalars(stmt.order_by(AlertRow.raised_at.desc())))


def get_alert(session: Session, alert_id: str) -> AlertRow | None:
    """The alert ``alert_id``, ``None`` if unknown."""
    return session.get(AlertRow, alert_id)
