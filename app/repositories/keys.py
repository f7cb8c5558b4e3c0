"""Client API key rows (``api_keys`` table)."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.orm import ApiKeyRow


def add(session: Session, row: ApiKeyRow) -> None:
    """Insert ``row`` (not flushed nor committed)."""
    session.add(row)


def all_rows(session: Session) -> list[ApiKeyRow]:
    """Every key, revoked ones included, oldest first."""
    return list(session.scalars(select(ApiKeyRow).order_by(ApiKeyRow.created_at, ApiKeyRow.id)))


def get(session: Session, key_id: str) -> ApiKeyRow | None:
    """The key ``key_id``, ``None`` if unknown."""
    return session.get(ApiKeyRow, key_id)


def by_digest(session: Session, key_sha256: str) -> ApiKeyRow | None:
    """The key whose hex sha256 is ``key_sha256``, ``None`` if unknown."""
    return session.scalars(select(ApiKeyRow).where(ApiKeyRow.key_sha256 == key_sha256)).first()


def live_scopes(session: Session) -> list[list[str]]:
    """The scopes of every unrevoked key."""
    return list(session.scalars(select(ApiKeyRow.scopes).where(ApiKeyRow.revoked_at.is_(None))))
