"""Client API keys: create (shown once, stored as sha256), list, revoke, look up by hash.

The database is the one source of truth: every request looks its key up by hash, so a
revocation made through any worker process holds in every process at once.
"""

from __future__ import annotations

import hashlib
import secrets
import uuid
from dataclasses import dataclass

from sqlalchemy.orm import Session

from app.audit import audit
from app.errors import NotFound
from app.orm import ApiKeyRow, utcnow
from app.repositories import keys as repo
from app.schemas.keys import SCOPES, KeyCreate, KeyCreated, KeyOut, Scope

#: Start of every key, so a leaked key is recognisable (e.g. by secret scanners).
KEY_PREFIX = "bsk_"
#: Characters of the key kept in ``prefix`` to recognise it in listings (prefix + 8).
SHOWN_CHARS = len(KEY_PREFIX) + 8


def digest(key: str) -> str:
    """Hex sha256 of a key as sent (what the table stores)."""
    return hashlib.sha256(key.encode("utf-8", "surrogateescape")).hexdigest()


def to_out(row: ApiKeyRow) -> KeyOut:
    """Listing view of a stored key (no secret)."""
    return KeyOut(id=row.id, name=row.name, prefix=row.prefix, scopes=row.scopes,
                  created_at=row.created_at, revoked_at=row.revoked_at)


def create(session: Session, data: KeyCreate) -> KeyCreated:
    """Store a new random key's hash and answer the key (its only appearance)."""
    key = KEY_PREFIX + secrets.token_urlsafe(32)
    row = ApiKeyRow(id=uuid.uuid4().hex, name=data.name, key_sha256=digest(key),
                    prefix=key[:SHOWN_CHARS], scopes=list(data.scopes), created_at=utcnow())
    repo.add(session, row)
    session.commit()
    audit("key.created", id=row.id, name=row.name, scopes=row.scopes)
    return KeyCreated(**to_out(row).model_dump(), key=key)


def list_all(session: Session) -> list[KeyOut]:
    """Every key, revoked ones included, oldest first."""
    return [to_out(row) for row in repo.all_rows(session)]


def revoke(session: Session, key_id: str) -> None:
    """Revoke a key at once; revoking a revoked key changes nothing (idempotent).

    Raises
    ------
    NotFound
        Unknown key id.
    """
    row = repo.get(session, key_id)
    if row is None:
        raise NotFound(f"API key {key_id!r} not found")
    if row.revoked_at is None:
        row.revoked_at = utcnow()
        session.commit()
        audit("key.revoked", id=row.id, name=row.name, scopes=row.scopes)


@dataclass(frozen=True)
class Principal:
    """Who sent a request: a stored key (``key_id``), the bootstrap admin or nobody."""

    key_id: str | None
    name: str
    scopes: frozenset[Scope]
    revoked: bool = False


#: The ``ADMIN_API_KEY`` holder: every scope.
BOOTSTRAP_ADMIN = Principal(None, "ADMIN_API_KEY", frozenset(SCOPES))
#: A request without a key in open mode: no scope.
ANONYMOUS = Principal(None, "anonymous", frozenset())


def lookup(session: Session, key: str) -> Principal | None:
    """The stored key ``key`` (found by its hash), None if unknown; ``admin`` implies
    ``ingest`` and ``read``."""
    row = repo.by_digest(session, digest(key))
    if row is None:
        return None
    scopes = frozenset(SCOPES) if "admin" in row.scopes else frozenset(
        s for s in SCOPES if s in row.scopes)
    return Principal(row.id, row.name, scopes, revoked=row.revoked_at is not None)


def any_live_admin(session: Session) -> bool:
    """Whether some unrevoked stored key has the ``admin`` scope."""
    return any("admin" in scopes for scopes in repo.live_scopes(session))
