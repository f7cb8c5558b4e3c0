"""Monitoring: a bridge's learnt state and its adoption (admin), drift alerts and their
acknowledgement (admin)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from app.deps import AdminDep, ReadScope, RuntimeDep, SessionDep
from app.routers.bridges import BridgeId
from app.schemas.common import error_responses
from app.schemas.monitoring import (
    AcknowledgeIn,
    AdoptIn,
    AdoptionOut,
    AlertOut,
    AlertStatus,
    StateOut,
)
from app.services import monitoring as service

router = APIRouter(prefix="/v1/bridges", tags=["monitoring"],
                   responses=error_responses(401, 403, 404))
AlertId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$")]


@router.get("/{bridge_id}/state", dependencies=[ReadScope], responses=error_responses(409))
def get_state(bridge_id: BridgeId, session: SessionDep, rt: RuntimeDep) -> StateOut:
    """E and damping learnt from the measured passages (mean, std, 95 % interval), the drift
    tests, the number of open alerts and every adoption."""
    return service.state(session, rt, bridge_id)


@router.post("/{bridge_id}/state/adopt", status_code=201,
              responses=error_responses(409, 413, 503))
def adopt_state(bridge_id: BridgeId, session: SessionDep, rt: RuntimeDep, _: AdminDep,
                data: AdoptIn | None = None) -> AdoptionOut:
    """Make the learnt state the bridge's inspected state (admin): later predictions and
    reliability queries use it; the learning restarts from it; the old state is kept."""
    return service.adopt(session, rt, bridge_id, data.note if data else None)


@router.get("/{bridge_id}/alerts", dependencies=[ReadScope])
def list_alerts(bridge_id: BridgeId, session: SessionDep, rt: RuntimeDep,
                status: AlertStatus | None = None) -> list[AlertOut]:
    """Drift alerts of the bridge, newest first (``status`` filters open or acknowledged)."""
    return service.alerts(session, rt, bridge_id, status)


@router.post("/{bridge_id}/alerts/{alert_id}/acknowledge",
              responses=error_responses(409, 413, 503))
def acknowledge_alert(bridge_id: BridgeId, alert_id: AlertId, session: SessionDep,
                      rt: RuntimeDep, _: AdminDep, data: AcknowledgeIn | None = None) -> AlertOut:
    """Acknowledge an open alert (admin); a later crossing opens a new one."""
    return service.acknowledge(session, rt, bridge_id, alert_id, data.note if data else None)
