"""Reliability, Sobol sensitivity and speed-limit queries (off the event loop)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query
from fastapi.concurrency import run_in_threadpool

from app.deps import RuntimeDep
from app.memory import release_memory
from app.schemas.bridges import BRIDGE_ID_PATTERN
from app.schemas.common import ERROR_RESPONSES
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

router = APIRouter(tags=["reliability"], responses=ERROR_RESPONSES)


@router.post("/v1/reliability")
async def reliability(data: ReliabilityIn, rt: RuntimeDep) -> ReliabilityOut:
    """P(criterion exceeded) per passage and over a period, by the method asked for."""
    async with rt.exceedance_slots:
        try:
            return await run_in_threadpool(compute_reliability, rt, data)
        finally:
            await run_in_threadpool(release_memory)


@router.post("/v1/sensitivity")
async def sensitivity(data: SensitivityIn, rt: RuntimeDep) -> SensitivityOut:
    """Sobol first-order and total indices of one passage's response."""
    async with rt.exceedance_slots:
        return await run_in_threadpool(compute_sensitivity, rt, data)


@router.get("/v1/bridges/{bridge_id}/speed-limits", tags=["bridges"])
async def speed_limits(
    bridge_id: Annotated[str, Path(pattern=BRIDGE_ID_PATTERN)],
    rt: RuntimeDep,
    passages_per_year: Annotated[
        float, Query(gt=0, le=1e7, description="Train passages a year on the bridge.")
    ] = 36_500.0,
) -> SpeedLimitsOut:
    """Highest speed (5 km/h steps) at which each criterion meets its 1-year EN 1990 target."""
    async with rt.exceedance_slots:
        return await run_in_threadpool(compute_speed_limits, rt, bridge_id, passages_per_year)
