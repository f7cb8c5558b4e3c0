"""Reliability, Sobol sensitivity and speed-limit queries (off the event loop)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query

from app.deps import ReadScope, RuntimeDep
from app.schemas.bridges import BRIDGE_ID_PATTERN
from app.schemas.common import error_responses
from app.schemas.reliability import (
    ReliabilityIn,
    ReliabilityOut,
    SensitivityIn,
    SensitivityOut,
    SpeedLimitsOut,
)
from app.services.reliability import (
    compute_reliability,
    compute_sensitivity,
    compute_speed_limits,
)

router = APIRouter(tags=["reliability"], responses=error_responses(401, 403, 404, 409),
                   dependencies=[ReadScope])


@router.post("/v1/reliability", responses=error_responses(413))
async def reliability(data: ReliabilityIn, rt: RuntimeDep) -> ReliabilityOut:
    """P(criterion exceeded) per passage and over a period, by the method asked for."""
    return await rt.run_query(compute_reliability, rt, data)


@router.post("/v1/sensitivity", responses=error_responses(413))
async def sensitivity(data: SensitivityIn, rt: RuntimeDep) -> SensitivityOut:
    """Sobol first-order and total indices of one passage's response."""
    return await rt.run_query(compute_sensitivity, rt, data)


@router.get("/v1/bridges/{bridge_id}/speed-limits", tags=["bridges"])
async def speed_limits(
    bridge_id: Annotated[str, Path(pattern=BRIDGE_ID_PATTERN)],
    rt: RuntimeDep,
    passages_per_year: Annotated[
        float, Query(gt=0, le=1e7, description="Train passages a year on the bridge.")
    ] = 36_500.0,
) -> SpeedLimitsOut:
    """Highest speed (5 km/h steps) at which each criterion meets its 1-year EN 1990 target."""
    return await rt.run_query(compute_speed_limits, rt, bridge_id, passages_per_year)
