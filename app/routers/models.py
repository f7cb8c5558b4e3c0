"""Surrogate model versions per bridge: list, get with card, activate (admin)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from app.deps import AdminDep, ReadScope, RuntimeDep, SessionDep
from app.routers.bridges import BridgeId
from app.schemas.common import error_responses
from app.schemas.models import ModelOut
from app.services import models as service

router = APIRouter(
    prefix="/v1/bridges/{bridge_id}/models", tags=["models"],
    responses=error_responses(401, 403, 404),
)
Version = Annotated[str, Path(pattern=r"^[A-Za-z0-9._-]{1,64}$", examples=["1"])]


@router.get("", dependencies=[ReadScope])
def list_models(bridge_id: BridgeId, session: SessionDep, rt: RuntimeDep) -> list[ModelOut]:
    """Registered versions of a bridge's surrogate."""
    return service.list_models(session, rt, bridge_id)


@router.get("/{version}", dependencies=[ReadScope])
def get_model(
    bridge_id: BridgeId, version: Version, session: SessionDep, rt: RuntimeDep
) -> ModelOut:
    """One version with its model card."""
    return service.get_model(session, rt, bridge_id, version)


@router.post("/{version}/activate", responses=error_responses(409, 503))
def activate_model(
    bridge_id: BridgeId, version: Version, session: SessionDep, rt: RuntimeDep, _: AdminDep
) -> ModelOut:
    """Verify (sha256), warm and atomically activate a version (admin).

    409 if the version's card records no passed activation gate (missing or failed).
    """
    return service.activate(session, rt, bridge_id, version)
