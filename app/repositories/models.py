"""Registered model rows (``models`` table)."""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.orm import ModelRow


def get(session: Session, bridge_id: str, version: str) -> ModelRow | None:
    """The registered version ``bridge_id/version``, ``None`` if unknown."""
    return session.get(ModelRow, (bridge_id, version))


def of_bridge(session: Session, bridge_id: str) -> list[ModelRow]:
    """Every registered version of a bridge (unordered)."""
    return list(session.scalars(select(ModelRow).where(ModelRow.bridge_id == bridge_id)))


def versions(session: Session, bridge_id: str) -> set[str]:
    """The registered version names of a bridge."""
    return set(session.scalars(select(ModelRow.version).where(ModelRow.bridge_id == bridge_id)))


def count(session: Session) -> int:
    """How many versions are registered, over every bridge."""
    return session.scalar(select(func.count()).select_from(ModelRow)) or 0


def add(session: Session, row: ModelRow) -> None:
    """Insert ``row`` (flushed, not committed)."""
    session.add(row)
    session.flush()
