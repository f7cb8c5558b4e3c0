"""API key schemas: scopes, the create request, the listing and the one-time creation answer."""

from __future__ import annotations

from typing import Literal, get_args

from pydantic import BaseModel, Field, field_validator

from app.schemas.common import StoredDatetime, StrictModel, with_examples

#: What a key may do: ``ingest`` posts passages, ``read`` queries data (every GET of data,
#: exceedance, reliability, sensitivity, speed limits, /metrics), ``admin`` everything under
#: admin and implies the other two.
Scope = Literal["ingest", "read", "admin"]
SCOPES: tuple[Scope, ...] = get_args(Scope)
#: Printable characters only (a name is written into the audit log).
KEY_NAME_PATTERN = r"^[^\x00-\x1f\x7f]+$"


class KeyCreate(StrictModel):
    """A new client key (admin); the key itself is answered once and stored only hashed."""

    model_config = with_examples({"name": "wayside-station-12", "scopes": ["ingest"]})

    name: str = Field(min_length=1, max_length=100, pattern=KEY_NAME_PATTERN,
                      description="Who holds the key (printable text, 1 to 100 characters).")
    scopes: list[Scope] = Field(min_length=1, max_length=len(SCOPES),
                                description="ingest, read and/or admin (admin implies both).")

    @field_validator("scopes")
    @classmethod
    def _distinct(cls, scopes: list[Scope]) -> list[Scope]:
        """Each scope once, in the order of :data:`SCOPES`."""
        return [scope for scope in SCOPES if scope in scopes]


class KeyOut(BaseModel):
    """A stored key without its secret: ``prefix`` is the key's first characters."""

    id: str
    name: str
    prefix: str
    scopes: list[Scope]
    created_at: StoredDatetime
    revoked_at: StoredDatetime | None


class KeyCreated(KeyOut):
    """The creation answer: the only time the key is shown."""

    key: str = Field(description="Send it as X-API-Key; it is not stored and not shown again.")
