"""Liveness and readiness probes."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool

from app import db
from app.deps import RuntimeDep
from app.errors import ServiceUnavailable
from app.schemas.common import error_responses

router = APIRouter(prefix="/health", tags=["health"], responses=error_responses())


@router.get("/live")
async def live() -> dict[str, str]:
    """The process answers."""
    return {"status": "live"}


@router.get("/ready", responses=error_responses(503))
async def ready(rt: RuntimeDep) -> dict[str, object]:
    """Ready when the database answers, the passage writer's last commit succeeded and at
    least one model is loaded (503 otherwise; a failed commit, e.g. on a full disk, keeps it
    503 until a commit succeeds again)."""
    if not await run_in_threadpool(db.answers, rt.engine):
        raise ServiceUnavailable("database not reachable")
    if rt.writer.last_failure is not None:
        raise ServiceUnavailable(
            f"the last passage commit failed ({rt.writer.last_failure}); ready again after "
            "the next successful commit"
        )
    if len(rt.models) == 0:
        raise ServiceUnavailable("no model loaded")
    return {"status": "ready", "models_loaded": len(rt.models)}
