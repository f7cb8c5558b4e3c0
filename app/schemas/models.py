"""Model registry and retrain-job schemas."""

from __future__ import annotations

from typing import Annotated, Any, Literal, get_args

from pydantic import BaseModel, Field, Strict

from app.schemas.bridges import BRIDGE_ID_PATTERN, DEFAULT_BRIDGE_ID
from app.schemas.common import Range, StoredDatetime, StrictModel, with_examples
from app.vocab import JobStatus


class ModelOut(BaseModel):
    """A registered surrogate version; ``card`` only on the single-model route."""

    bridge_id: str
    version: str
    model_id: str
    active: bool
    sha256: str
    registered_at: StoredDatetime
    features: list[str]
    outputs: list[str]
    gate_passed: bool | None = Field(
        description="The card's activation gate: true passed, false failed, null no gate."
    )
    gate_reasons: list[str] = Field(description="Why the gate failed (empty if it passed).")
    activatable: bool = Field(
        description="Whether admin activation is allowed (a valid card with a passed gate); "
        "start-up auto-activates only such versions."
    )
    card: dict[str, Any] | None = None


#: Sampling plans a retrain may use (simcore ``pipeline.RETRAIN_PLANS``).
RetrainPlan = Literal["table3", "envelope"]
RETRAIN_PLANS: tuple[str, ...] = get_args(RetrainPlan)
#: Fewest training passages of a retrain (simcore ``pipeline.MIN_RETRAIN_SAMPLES``: 20 % of
#: them calibrate the surrogate's own error). Copied: the service never imports simcore;
#: ``tests/app/test_retrain_contract.py`` checks both sides agree.
MIN_RETRAIN_SAMPLES = 100
#: Most training passages one retrain may simulate (the server's cap; a car31 passage takes
#: a few seconds of one core, so 10 000 is several hours on a small machine).
MAX_RETRAIN_SAMPLES = 10_000
#: Allowed ``n_samples`` of a retrain; the OpenAPI schema states the same minimum and maximum.
RETRAIN_SAMPLES_RANGE = Range(MIN_RETRAIN_SAMPLES, MAX_RETRAIN_SAMPLES)


class RetrainIn(StrictModel):
    """Start a simcore campaign + validation campaign + training + gate for one bridge (admin).

    The bridge must exist and its stored definition must be a valid simcore bridge; checked
    before the job is created (422 naming the field and the allowed range otherwise).
    """

    bridge_id: str = Field(pattern=BRIDGE_ID_PATTERN)
    plan: RetrainPlan = Field(
        "envelope",
        description="Sampling plan of the training campaign, centred on the bridge's "
        "inspection state (its E and damping).",
    )
    n_samples: Annotated[int, Strict(), RETRAIN_SAMPLES_RANGE] = Field(
        1200,
        description="Simulated training passages; the validation campaign adds "
        "max(40, n_samples // 4) more.",
    )
    seed: int = Field(0, ge=0, le=2**63 - 1)
    activate: bool = Field(
        False,
        description="Activate the new version when the job succeeds. Only a candidate whose "
        "activation gate passed is ever written, so only such a model can be activated.",
    )

    model_config = with_examples(
        {
            "bridge_id": DEFAULT_BRIDGE_ID,
            "plan": "envelope",
            "n_samples": 1200,
            "seed": 0,
            "activate": False,
        }
    )


class JobGate(BaseModel):
    """The activation gate's verdict on the candidate (simcore ``GateResult``)."""

    passed: bool
    checked_at: str
    validation: dict[str, Any] = Field(
        description="The validation campaign: file, sha256, n_samples, plan, seed."
    )
    thresholds: dict[str, float | int]
    metrics: dict[str, dict[str, float | int]] = Field(
        description="The candidate's metrics on the validation passages, by output "
        "(n, mean_abs_rel_error, max_abs_rel_error, rmse, skill, coverage_90)."
    )
    active_model: str | None = Field(description="The active model it was compared with.")
    active_metrics: dict[str, dict[str, float | int]] | None = Field(
        description="The active model's metrics on the same passages."
    )
    reasons: list[str] = Field(description="Why the gate failed (empty if it passed).")


class JobOut(BaseModel):
    """State of a retrain job.

    ``succeeded``: version ``version`` is registered (and active if asked), ``metrics`` are its
    card's held-out metrics and ``gate`` its passed gate. ``rejected``: the candidate failed
    the gate, nothing was written or registered, ``gate`` says why; the active model is
    untouched. ``failed``: ``error`` says what went wrong; the active model is untouched.
    ``cancelled``: stopped by an admin, nothing registered.
    """

    id: str
    bridge_id: str
    status: JobStatus
    progress: float = Field(description="0 to 1.")
    message: str
    params: dict[str, Any]
    version: str = Field(description="Version the job writes if its candidate passes the gate.")
    metrics: dict[str, Any] | None = Field(
        description="Held-out metrics of the registered model by output (succeeded jobs)."
    )
    gate: JobGate | None = Field(
        description="The activation gate's result (succeeded and rejected jobs)."
    )
    error: str | None
    created_at: StoredDatetime
    started_at: StoredDatetime | None
    finished_at: StoredDatetime | None
