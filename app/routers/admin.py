"""Admin: retrain jobs."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path, Query, Request, Response
from fastapi.exceptions import RequestValidationError

from app.deps import AdminDep, RuntimeDep, SessionDep
from app.schemas.bridges import BRIDGE_ID_PATTERN
from app.schemas.common import error_responses
from app.schemas.models import JobOut, RetrainIn
from app.services import retrain as service
from app.vocab import JobStatus

router = APIRouter(prefix="/admin", tags=["admin"], responses=error_responses(401, 403, 503))
#: Most jobs one listing returns.
MAX_JOBS_LISTED = 500
JobId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$")]


#: The 202 of a retrain names its job.
_QUEUED: dict[int | str, dict[str, Any]] = {202: {
    "description": "The job, queued.",
    "headers": {"Location": {"description": "Path of the job (GET it to follow the job).",
                             "schema": {"type": "string"}}},
}}


@router.post("/retrain", status_code=202, responses={**_QUEUED, **error_responses(409, 413)})
def retrain(
    data: RetrainIn,
    request: Request,
    response: Response,
    session: SessionDep,
    rt: RuntimeDep,
    _: AdminDep,
) -> JobOut:
    """Check the request, then start campaign + validation campaign + training + activation
    gate in a worker process; 202 with the queued job, ``Location`` naming the job.

    422 (naming the field and the allowed range or values) for a plan other than table3 or
    envelope, ``n_samples`` outside the allowed range, an unknown bridge or a bridge whose
    stored definition is not a valid simcore bridge; no job is created then.
    """
    try:
        job = service.start(session, rt, data)
    except service.InvalidRetrain as exc:
        # Same body as the schema's own 422s: {"error", "detail", "fields"}.
        raise RequestValidationError(
            [{"type": "value_error", "loc": ("body", exc.field), "msg": exc.detail}]
        ) from None
    response.headers["Location"] = request.app.url_path_for("get_job", job_id=job.id)
    return job


@router.get("/jobs")
def list_jobs(
    session: SessionDep,
    _: AdminDep,
    bridge_id: Annotated[str | None, Query(pattern=BRIDGE_ID_PATTERN)] = None,
    status: Annotated[JobStatus | None, Query()] = None,
    limit: Annotated[int, Query(ge=1, le=MAX_JOBS_LISTED)] = 50,
) -> list[JobOut]:
    """Retrain jobs, newest first, optionally of one bridge and in one state."""
    return service.list_jobs(session, bridge_id, status, limit)


@router.get("/jobs/{job_id}", responses=error_responses(404))
def get_job(job_id: JobId, session: SessionDep, _: AdminDep) -> JobOut:
    """Status (queued, running, succeeded, rejected, failed, cancelled), progress, the
    activation gate's result, metrics and error of a retrain job."""
    return service.get(session, job_id)


@router.post("/jobs/{job_id}/cancel", responses=error_responses(404, 409))
def cancel_job(job_id: JobId, session: SessionDep, rt: RuntimeDep, _: AdminDep) -> JobOut:
    """Cancel a queued or running job: it ends ``cancelled``, its worker process tree is
    killed and nothing is registered. 409 if the job has ended (or is registering its
    model), 404 if unknown."""
    return service.cancel(session, rt, job_id)
