"""Admin: retrain jobs."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path
from fastapi.exceptions import RequestValidationError

from app.deps import AdminDep, RuntimeDep, SessionDep
from app.schemas.common import ERROR_RESPONSES
from app.schemas.models import JobOut, RetrainIn
from app.services import retrain as service

router = APIRouter(prefix="/admin", tags=["admin"], responses=ERROR_RESPONSES)


@router.post("/retrain", status_code=202)
def retrain(data: RetrainIn, session: SessionDep, rt: RuntimeDep, _: AdminDep) -> JobOut:
    """Check the request, then start campaign + validation campaign + training + activation
    gate in a worker process; 202 with the queued job.

    422 (naming the field and the allowed range or values) for a plan other than table3 or
    envelope, ``n_samples`` outside the allowed range, an unknown bridge or a bridge whose
    stored definition is not a valid simcore bridge; no job is created then.
    """
    try:
        return service.start(session, rt, data)
    except service.InvalidRetrain as exc:
        # Same body as the schema's own 422s: {"error", "detail", "fields"}.
        raise RequestValidationError(
            [{"type": "value_error", "loc": ("body", exc.field), "msg": exc.detail}]
        ) from None


@router.get("/jobs/{job_id}")
def get_job(
    job_id: Annotated[str, Path(pattern=r"^[0-9a-f]{32}$")], session: SessionDep, _: AdminDep
) -> JobOut:
    """Status (queued, running, succeeded, rejected, failed), progress, the activation gate's
    result, metrics and error of a retrain job."""
    return service.get(session, job_id)
