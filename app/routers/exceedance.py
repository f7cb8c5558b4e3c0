"""Exceedance probability queries."""

from __future__ import annotations

from fastapi import APIRouter

from app.deps import ReadScope, RuntimeDep
from app.schemas.common import error_responses
from app.schemas.exceedance import ExceedanceIn, ExceedanceOut
from app.services.exceedance import compute

router = APIRouter(prefix="/v1/exceedance", tags=["exceedance"],
                   responses=error_responses(401, 403, 404, 409, 413), dependencies=[ReadScope])


@router.post("")
async def exceedance(data: ExceedanceIn, rt: RuntimeDep) -> ExceedanceOut:
    """Monte Carlo P(response > limit) through the surrogate, off the event loop."""
    return await rt.run_query(compute, rt, data)
