"""Bridges: list, get, summary of the stored passages, create (admin), inspection update
(admin)."""

from __future__ import annotations

from typing import Annotated

import orjson
from fastapi import APIRouter, Path, Query, Response

from app.deps import AdminDep, ReadScope, RuntimeDep, SessionDep
from app.schemas.bridges import BRIDGE_ID_PATTERN, BridgeCreate, BridgeOut, BridgeUpdate
from app.schemas.common import UtcSafeDatetime, error_responses
from app.schemas.summary import BridgeSummary, Bucket
from app.services import bridges as service
from app.services import passages

router = APIRouter(prefix="/v1/bridges", tags=["bridges"], responses=error_responses(401, 403))
BridgeId = Annotated[str, Path(pattern=BRIDGE_ID_PATTERN, examples=["paper-23m"])]
_SINCE = ("passed_at >= since (ISO 8601 with zone); default: until minus 7 days (hour), "
          "365 days (day) or 3653 days (month)")
_UNTIL = "passed_at < until (ISO 8601 with zone); default: now"
_BUCKET = "UTC calendar hour, day or month"


@router.get("", dependencies=[ReadScope])
def list_bridges(rt: RuntimeDep) -> list[BridgeOut]:
    """Every bridge with its limits and active model version."""
    return sorted(rt.bridges.values(), key=lambda b: b.id)


@router.get("/{bridge_id}", dependencies=[ReadScope], responses=error_responses(404))
def get_bridge(bridge_id: BridgeId, rt: RuntimeDep) -> BridgeOut:
    """One bridge."""
    return rt.bridge(bridge_id)


@router.get("/{bridge_id}/summary", dependencies=[ReadScope], responses=error_responses(404))
def get_summary(
    bridge_id: BridgeId,
    rt: RuntimeDep,
    session: SessionDep,
    since: Annotated[UtcSafeDatetime | None, Query(description=_SINCE)] = None,
    until: Annotated[UtcSafeDatetime | None, Query(description=_UNTIL)] = None,
    bucket: Annotated[Bucket, Query(description=_BUCKET)] = "day",
) -> BridgeSummary:
    """The bridge's passages per UTC hour, day or month: count, verdicts, and the maximum
    and 95th percentile (an upper bound within 1 %) of each criterion's utilisation and each
    measured response. Whole days and hours come from the rollups and include archived
    passages; a partial hour at either end (since or until not on the hour) counts the
    stored passages only."""
    body = passages.summary(rt, session, bridge_id, since, until, bucket)
    return Response(  # type: ignore[return-value]
        orjson.dumps(body, option=orjson.OPT_UTC_Z), media_type="application/json")


@router.post("", status_code=201, responses={**error_responses(409, 413, 503), 201: {
    "description": "Created", "headers": {"Location": {
        "description": "URL of the new bridge", "schema": {"type": "string"}}}}})
def create_bridge(
    data: BridgeCreate, session: SessionDep, rt: RuntimeDep, _: AdminDep, response: Response
) -> BridgeOut:
    """Create a bridge (admin); ``Location`` names its URL."""
    created = service.create(session, rt, data)
    response.headers["Location"] = f"{router.prefix}/{created.id}"
    return created


@router.patch("/{bridge_id}", responses=error_responses(404, 413, 503))
def update_bridge(
    bridge_id: BridgeId, data: BridgeUpdate, session: SessionDep, rt: RuntimeDep, _: AdminDep
) -> BridgeOut:
    """Update inspection values or limits (admin)."""
    return service.update(session, rt, bridge_id, data)
