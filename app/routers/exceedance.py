"""Exceedance probability queries."""

from __future__ import annotations

from fastapi import APIRouter

from app.deps import ReadScope, RuntimeDep
from app.schemas.common import ERROR_RESPONSES
from app.schemas.exceedance import ExceedanceIn, ExceedanceOut
from app.services.exceedance import compute

router = APIRouter(prefix="/v1/exceedance", tags=["exceedance"], responses=ERROR_RESPONSES,
                   dependencies=[ReadScope])


@router.post("")
async def exceedance(data: ExceedanceIn, rt: RuntimeDep) -> ExceedanceOut:
    """Monte Carlo P(response > limit) through the surrogate, off the event loop."""
    return await rt.run_query(compute, rt, data)
