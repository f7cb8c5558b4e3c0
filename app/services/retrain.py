"""Retrain jobs: check the request, start (one per bridge), record outcomes, recover after a stop.

A retrain must earn activation: the worker (``simcore.retrain.retrain``) simulates a training
and an independent validation campaign on the bridge's full definition, trains a candidate and
checks it against the activation gate and the bridge's active model. A candidate that fails
the gate is never written; its job ends ``rejected`` with the gate's metrics and reasons, and
the active model keeps serving.

Retrained versions are written under ``RETRAINED_MODELS_DIR``, never into the shipped
``MODELS_DIR``; version numbers continue across both. Every change of a job's state is fenced
by its current state (an ``UPDATE ... WHERE status = ...``), so a job failed by a restart or
cancelled is never overwritten, and a model is registered only from a job still ``running``.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import uuid
from pathlib import Path
from typing import Any

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.audit import audit
from app.errors import Conflict, DomainError, InvalidInput, InvalidModel, NotFound
from app.orm import JOB_ACTIVE_STATES, JobRow, utcnow
from app.repositories import models as model_repo
from app.repositories import retrain_jobs as repo
from app.runtime import Runtime
from app.schemas.bridges import BRIDGE_RANGES, BridgeOut
from app.schemas.models import JobOut, RetrainIn
from app.services import models as model_service
from app.services.bridges import simcore_bridge_config
from app.settings import Settings
from app.surrogate import read_card

log = logging.getLogger(__name__)

#: Message of a ``running`` job whose model is being registered: too late to cancel it.
REGISTERING = "registering the model"


class InvalidRetrain(InvalidInput):
    """A retrain request the schema cannot refuse on its own; ``field`` names the culprit."""

    def __init__(self, field: str, detail: str) -> None:
        super().__init__(detail)
        self.field = field


def to_out(row: JobRow) -> JobOut:
    """Schema view of a job."""
    return JobOut.model_validate(row, from_attributes=True)


def next_version(session: Session, models_dirs: list[Path], bridge_id: str) -> str:
    """Smallest integer version above every registered, job or on-disk version of the bridge
    (on disk: in any of ``models_dirs``)."""
    names = model_repo.versions(session, bridge_id) | repo.versions(session, bridge_id)
    for models_dir in models_dirs:
        bridge_dir = models_dir / bridge_id
        if bridge_dir.is_dir():
            names |= {p.name for p in bridge_dir.iterdir()}
    numbers = [int(n) for n in names if n.isdigit()]
    return str(max(numbers, default=0) + 1)


def campaign_bridge(rt: Runtime, bridge_id: str) -> tuple[BridgeOut, dict[str, float]]:
    """The bridge record and its simcore ``bridge`` section, checked.

    Raises
    ------
    InvalidRetrain
        Unknown bridge, a continuous girder (simcore's surrogate scaling supports one span so
        far) or a stored property outside simcore's range (field ``bridge_id``).
    """
    bridge = rt.bridges.get(bridge_id)
    if bridge is None:
        raise InvalidRetrain("bridge_id", f"bridge {bridge_id!r} not found")
    if len(bridge.spans_m) > 1:
        raise InvalidRetrain(
            "bridge_id",
            f"bridge {bridge_id!r} is a continuous girder of {len(bridge.spans_m)} spans: the "
            "surrogate's physics scaling supports a single span so far, so the service cannot "
            "retrain it; register a model trained for it under MODELS_DIR",
        )
    config = simcore_bridge_config(bridge)
    checked: dict[str, float] = {}
    for name, allowed in BRIDGE_RANGES.items():
        value = config.get(name)
        if not isinstance(value, float) or not math.isfinite(value) or not allowed.contains(
                value):
            raise InvalidRetrain(
                "bridge_id",
                f"bridge {bridge_id!r} has an invalid definition: {name} = {value!r}, "
                f"allowed {allowed.text()}; correct it with PATCH /v1/bridges/{bridge_id}",
            )
        checked[name] = value
    return bridge, checked


def active_model_dir(session: Session, bridge: BridgeOut) -> Path | None:
    """Directory of the bridge's active model (what a candidate must not be worse than)."""
    if bridge.active_model_version is None:
        return None
    row = model_repo.get(session, bridge.id, bridge.active_model_version)
    return None if row is None else Path(row.path)


def worker_kwargs(
    req: RetrainIn,
    bridge: dict[str, float],
    models_dir: Path,
    version: str,
    active_model_dir: Path | None,
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Keyword arguments of ``simcore.retrain.retrain`` for a job (``progress`` is added by
    the worker); plain values, sent to the spawned process. ``scheduler`` (a Dask scheduler
    address, sent only when set) runs the campaigns on that cluster."""
    kwargs: dict[str, Any] = {
        "bridge_id": req.bridge_id,
        "bridge": dict(bridge),
        "plan": req.plan,
        "n_samples": req.n_samples,
        "seed": req.seed,
        "models_dir": str(models_dir.resolve()),
        "version": version,
        "active_model_dir": None if active_model_dir is None else str(active_model_dir),
    }
    if scheduler is not None:
        kwargs["scheduler"] = scheduler
    return kwargs


def model_dirs(settings: Settings) -> list[Path]:
    """Where registered versions live: the shipped ``MODELS_DIR`` (read only) and
    ``RETRAINED_MODELS_DIR`` (where retrains write)."""
    return [settings.models_dir, settings.retrained_models_dir]


def start(session: Session, rt: Runtime, req: RetrainIn) -> JobOut:
    """Check the request, queue a retrain and launch its worker.

    Raises
    ------
    InvalidRetrain
        Unknown bridge or an invalid stored bridge definition (nothing is queued).
    Conflict
        A retrain of this bridge is already queued or running.
    """
    bridge, config = campaign_bridge(rt, req.bridge_id)
    running = repo.active_id(session, req.bridge_id)
    if running is not None:
        raise Conflict(f"a retrain of bridge {req.bridge_id!r} is already active (job {running})")
    version = next_version(session, model_dirs(rt.settings), req.bridge_id)
    active = active_model_dir(session, bridge)
    row = JobRow(
        id=uuid.uuid4().hex,
        bridge_id=req.bridge_id,
        status="queued",
        progress=0.0,
        message="queued",
        params=req.model_dump(),
        version=version,
        created_at=utcnow(),
    )
    repo.add(session, row)
    try:
        session.commit()
    except IntegrityError:
        session.rollback()
        raise Conflict(f"a retrain of bridge {req.bridge_id!r} is already active") from None
    rt.settings.retrained_models_dir.mkdir(parents=True, exist_ok=True)
    kwargs = worker_kwargs(req, config, rt.settings.retrained_models_dir, version, active,
                           rt.settings.retrain_dask_scheduler)
    audit("job.queued", job_id=row.id, bridge_id=row.bridge_id, version=version,
          params=row.params)
    rt.jobs.launch(
        row.id, kwargs, lambda job_id, outcome, payload: finish(rt, job_id, outcome, payload)
    )
    return to_out(row)


def finish(rt: Runtime, job_id: str, outcome: str, payload: str) -> None:
    """Record a worker's outcome; whatever goes wrong here, the job ends terminal.

    ``ok``: register the new version (card and sha256 checked; its gate must have passed)
    and activate it if asked, only if the job is still ``running``. ``rejected``: store the
    gate result, register nothing. ``error``: store the message. The active model is changed
    only by a successful activation. A job that was failed or cancelled meanwhile keeps its
    state; the version directory of a job that did not succeed is removed.
    """
    try:
        _finish(rt, job_id, outcome, payload)
    except Exception as exc:
        log.exception("recording the outcome of job %s failed", job_id)
        with rt.sessions() as session:
            reason = f"recording the outcome failed: {exc!r}"[:2000]
            if fail_active(session, reason, [job_id]):
                audit("job.failed", job_id=job_id, error=reason)
    with rt.sessions() as session:
        job = repo.get(session, job_id)
        if job is not None:
            discard_unregistered(session, rt.settings, job)


def _finish(rt: Runtime, job_id: str, outcome: str, payload: str) -> None:
    with rt.sessions() as session:
        job = repo.get(session, job_id)
        if job is None:
            return
        status, error, metrics, gate = "failed", None, None, None
        message = "failed"
        if outcome == "rejected":
            gate = json.loads(payload)
            status, message = "rejected", "rejected by the activation gate"
        elif outcome == "ok":
            if not _claim(session, job_id):
                log.warning("job %s is no longer running; its model is not registered", job_id)
                return
            try:
                status, metrics, gate, message = _register(session, rt, job, Path(payload))
            except DomainError as exc:
                session.rollback()
                error = f"model refused: {exc.detail}"
        else:
            error = payload
        values: dict[str, Any] = {"status": status, "message": message, "error": error,
                                  "metrics": metrics, "gate": gate, "finished_at": utcnow()}
        if status != "failed":
            values["progress"] = 1.0
        ended = repo.end_if_active(session, job_id, values)
        session.commit()
        if ended:
            audit(f"job.{status}", job_id=job_id, bridge_id=job.bridge_id, version=job.version,
                  error=error)


def _claim(session: Session, job_id: str) -> bool:
    """Mark a ``running`` job as registering its model (no longer cancellable); ``False``
    when it is not running any more (failed by a restart, cancelled)."""
    claimed = repo.update_if_status(session, job_id, "running", {"message": REGISTERING})
    session.commit()
    return bool(claimed)


def discard_unregistered(session: Session, settings: Settings, job: JobRow) -> None:
    """Remove the version directory a job that did not succeed left in RETRAINED_MODELS_DIR
    (a worker cut short after its export), so that no later scan registers it."""
    if job.status in ("succeeded", *JOB_ACTIVE_STATES):
        return
    if model_repo.get(session, job.bridge_id, job.version) is not None:
        return
    leftover = settings.retrained_models_dir / job.bridge_id / job.version
    if leftover.is_dir():
        log.warning("removing %s, written by job %s which ended %s", leftover, job.id,
                    job.status)
        shutil.rmtree(leftover, ignore_errors=True)


def discard_all_unregistered(session: Session, settings: Settings) -> None:
    """:func:`discard_unregistered` for every job that ended without success (start-up)."""
    for job in repo.ended_without_success(session):
        discard_unregistered(session, settings, job)


def _register(
    session: Session, rt: Runtime, job: JobRow, model_dir: Path
) -> tuple[str, dict[str, Any] | None, dict[str, Any] | None, str]:
    """Register (and maybe activate) a written model: ``(status, metrics, gate, message)``.

    A model whose card records no passed gate breaks the worker's contract (simcore writes
    only passing candidates): a failed gate makes the job ``rejected``, a missing one is
    refused; neither is registered.
    """
    card = read_card(model_dir)
    if (card.bridge_id, card.version) != (job.bridge_id, job.version):
        raise InvalidModel(
            f"worker wrote {card.bridge_id}/{card.version}, expected {job.bridge_id}/{job.version}"
        )
    gate = card.data.get("gate")
    if card.gate is None:
        raise InvalidModel(f"{model_dir}: the card records no activation gate")
    if not card.gate.passed:
        return "rejected", None, gate, "rejected by the activation gate"
    row = model_service.register_dir(session, model_dir)
    metrics = {o["name"]: o.get("metrics") for o in row.card["outputs"]}
    message = f"model {row.bridge_id}/{row.version} registered"
    if job.params.get("activate"):
        model_service.activate(session, rt, row.bridge_id, row.version)
        message += " and activated"
    return "succeeded", metrics, gate, message


def get(session: Session, job_id: str) -> JobOut:
    """One job."""
    row = repo.get(session, job_id)
    if row is None:
        raise NotFound(f"job {job_id!r} not found")
    return to_out(row)


def list_jobs(
    session: Session, bridge_id: str | None, status: str | None, limit: int
) -> list[JobOut]:
    """Jobs, newest first, optionally of one bridge and in one state."""
    return [to_out(row) for row in repo.newest(session, bridge_id, status, limit)]


def cancel(session: Session, rt: Runtime, job_id: str) -> JobOut:
    """Cancel a queued or running job: it ends ``cancelled`` and its worker tree is killed.

    Raises
    ------
    NotFound
        Unknown job.
    Conflict
        The job has ended already, or is registering its model.
    """
    cancelled = repo.cancel_if_active(session, job_id, REGISTERING, utcnow())
    session.commit()
    row = repo.get(session, job_id)
    if row is None:
        raise NotFound(f"job {job_id!r} not found")
    if not cancelled:
        if row.status in JOB_ACTIVE_STATES:
            raise Conflict(f"job {job_id} is registering its model and can no longer be "
                           "cancelled")
        raise Conflict(f"job {job_id} has ended already ({row.status}); only a queued or "
                       "running job can be cancelled")
    rt.jobs.cancel(job_id)
    audit("job.cancelled", job_id=job_id, bridge_id=row.bridge_id, version=row.version)
    session.refresh(row)
    return to_out(row)


def fail_active(session: Session, reason: str, job_ids: list[str] | None = None) -> int:
    """Mark queued/running jobs (all, or ``job_ids``) failed; returns how many."""
    failed = repo.fail_active(session, reason, job_ids, utcnow())
    session.commit()
    return failed
