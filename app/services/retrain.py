"""Retrain jobs: check the request, start (one per bridge), record outcomes, recover after a stop.

A retrain must earn activation: the worker (``simcore.pipeline.retrain``) simulates a training
and an independent validation campaign on the bridge's full definition, trains a candidate and
checks it against the activation gate and the bridge's active model. A candidate that fails
the gate is never written; its job ends ``rejected`` with the gate's metrics and reasons, and
the active model keeps serving.
"""

from __future__ import annotations

import json
import logging
import math
import uuid
from pathlib import Path
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.errors import Conflict, DomainError, InvalidInput, InvalidModel, NotFound
from app.orm import JOB_ACTIVE_STATES, JobRow, ModelRow, utcnow
from app.runtime import Runtime
from app.schemas.bridges import BRIDGE_RANGES, BridgeOut
from app.schemas.models import JobOut, RetrainIn
from app.services import models as model_service
from app.services.bridges import simcore_bridge_config
from app.surrogate import read_card

log = logging.getLogger(__name__)


class InvalidRetrain(InvalidInput):
    """A retrain request the schema cannot refuse on its own; ``field`` names the culprit."""

    def __init__(self, field: str, detail: str) -> None:
        super().__init__(detail)
        self.field = field


def to_out(row: JobRow) -> JobOut:
    """Schema view of a job."""
    return JobOut.model_validate(row, from_attributes=True)


def next_version(session: Session, models_dir: Path, bridge_id: str) -> str:
    """Smallest integer version above every registered or on-disk version of the bridge."""
    names = set(session.scalars(select(ModelRow.version).where(ModelRow.bridge_id == bridge_id)))
    names |= set(session.scalars(select(JobRow.version).where(JobRow.bridge_id == bridge_id)))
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
        Unknown bridge, or a stored property outside simcore's range (field ``bridge_id``).
    """
    bridge = rt.bridges.get(bridge_id)
    if bridge is None:
        raise InvalidRetrain("bridge_id", f"bridge {bridge_id!r} not found")
    config = simcore_bridge_config(bridge)
    for name, allowed in BRIDGE_RANGES.items():
        value = config.get(name)
        if value is None or not math.isfinite(value) or not allowed.contains(value):
            raise InvalidRetrain(
                "bridge_id",
                f"bridge {bridge_id!r} has an invalid definition: {name} = {value!r}, "
                f"allowed {allowed.text()}; correct it with PATCH /v1/bridges/{bridge_id}",
            )
    return bridge, config


def active_model_dir(session: Session, bridge: BridgeOut) -> Path | None:
    """Directory of the bridge's active model (what a candidate must not be worse than)."""
    if bridge.active_model_version is None:
        return None
    row = session.get(ModelRow, (bridge.id, bridge.active_model_version))
    return None if row is None else Path(row.path)


def worker_kwargs(
    req: RetrainIn,
    bridge: dict[str, float],
    models_dir: Path,
    version: str,
    active_model_dir: Path | None,
) -> dict[str, Any]:
    """Keyword arguments of ``simcore.pipeline.retrain`` for a job (``progress`` is added by
    the worker); plain values, sent to the spawned process."""
    return {
        "bridge_id": req.bridge_id,
        "bridge": dict(bridge),
        "plan": req.plan,
        "n_samples": req.n_samples,
        "seed": req.seed,
        "models_dir": str(models_dir.resolve()),
        "version": version,
        "active_model_dir": None if active_model_dir is None else str(active_model_dir),
    }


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
    running = session.scalar(
        select(JobRow.id).where(
            JobRow.bridge_id == req.bridge_id, JobRow.status.in_(JOB_ACTIVE_STATES)
        )
    )
    if running is not None:
        raise Conflict(f"a retrain of bridge {req.bridge_id!r} is already active (job {running})")
    version = next_version(session, rt.settings.models_dir, req.bridge_id)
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
    session.add(row)
    try:
        session.commit()
    except IntegrityError:
        session.rollback()
        raise Conflict(f"a retrain of bridge {req.bridge_id!r} is already active") from None
    kwargs = worker_kwargs(req, config, rt.settings.models_dir, version, active)
    rt.jobs.launch(
        row.id, kwargs, lambda job_id, outcome, payload: finish(rt, job_id, outcome, payload)
    )
    return to_out(row)


def finish(rt: Runtime, job_id: str, outcome: str, payload: str) -> None:
    """Record a worker's outcome; whatever goes wrong here, the job ends terminal.

    ``ok``: register the new version (card and sha256 checked; its gate must have passed)
    and activate it if asked. ``rejected``: store the gate result, register nothing.
    ``error``: store the message. The active model is changed only by a successful
    activation.
    """
    try:
        _finish(rt, job_id, outcome, payload)
    except Exception as exc:
        log.exception("recording the outcome of job %s failed", job_id)
        with rt.sessions() as session:
            fail_active(session, f"recording the outcome failed: {exc!r}"[:2000], [job_id])


def _finish(rt: Runtime, job_id: str, outcome: str, payload: str) -> None:
    with rt.sessions() as session:
        job = session.get(JobRow, job_id)
        if job is None:
            return
        status, error, metrics, gate = "failed", None, None, None
        message = "failed"
        if outcome == "rejected":
            gate = json.loads(payload)
            status, message = "rejected", "rejected by the activation gate"
        elif outcome == "ok":
            try:
                status, metrics, gate, message = _register(session, rt, job, Path(payload))
            except DomainError as exc:
                session.rollback()
                error = f"model refused: {exc.detail}"
        else:
            error = payload
        job = session.get(JobRow, job_id)
        assert job is not None
        job.status, job.message, job.finished_at = status, message, utcnow()
        job.error, job.metrics, job.gate = error, metrics, gate
        job.progress = 1.0 if status != "failed" else job.progress
        session.commit()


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
    row = session.get(JobRow, job_id)
    if row is None:
        raise NotFound(f"job {job_id!r} not found")
    return to_out(row)


def fail_active(session: Session, reason: str, job_ids: list[str] | None = None) -> int:
    """Mark queued/running jobs (all, or ``job_ids``) failed; returns how many."""
    stmt = update(JobRow).where(JobRow.status.in_(JOB_ACTIVE_STATES))
    if job_ids is not None:
        stmt = stmt.where(JobRow.id.in_(job_ids))
    result = session.execute(
        stmt.values(status="failed", error=reason, message="failed", finished_at=utcnow())
    )
    session.commit()
    return int(result.rowcount)  # type: ignore[attr-defined]
