"""Admin: client API keys (create, list, revoke)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Response

from app.deps import AdminDep, SessionDep
from app.schemas.common import error_responses
from app.schemas.keys import KeyCreate, KeyCreated, KeyOut
from app.services import keys as service

router = APIRouter(
    prefix="/admin/keys", tags=["admin"], responses=error_responses(401, 403, 503)
)
KeyId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$")]


@router.post("", status_code=201, responses=error_responses(413))
def create_key(data: KeyCreate, session: SessionDep, response: Response, _: AdminDep) -> KeyCreated:
    """Create a key with the given scopes; 201 with the key, shown this once (only its sha256
    is stored)."""
    created = service.create(session, data)
    response.headers["Location"] = f"{router.prefix}/{created.id}"
    return created


@router.get("")
def list_keys(session: SessionDep, _: AdminDep) -> list[KeyOut]:
    """Every key, revoked ones included, without secrets (id, name, prefix, scopes, dates)."""
    return service.list_all(session)


@router.delete("/{key_id}", status_code=204, responses=error_responses(404))
def revoke_key(key_id: KeyId, session: SessionDep, _: AdminDep) -> Response:
    """Revoke a key: refused (401) by every worker from the next request on. Revoking a revoked
    key is 204 again (idempotent); 404 for an unknown id."""
    service.revoke(session, key_id)
    return Response(status_code=204)
