"""Model registry and retrain-job schemas."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field

from app.schemas.bridges import BRIDGE_ID_PATTERN, DEFAULT_BRIDGE_ID
from app.schemas.common import StrictModel, with_examples
from app.vocab import JobStatus


class ModelOut(BaseModel):
    """A registered surrogate version; ``card`` only on the single-model route."""

    bridge_id: str
    version: str
    model_id: str
    active: bool
    sha256: str
    registered_at: datetime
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


class RetrainIn(StrictModel):
    """Start a simcore campaign + training + export for one bridge (admin)."""

    bridge_id: str = Field(pattern=BRIDGE_ID_PATTERN)
    plan: str = Field(
        "envelope", pattern=r"^[a-z0-9_]{1,32}$", description="simcore sampling plan name."
    )
    n_samples: int = Field(1200, ge=10, le=100_000, description="Simulated passages.")
    seed: int = Field(0, ge=0, le=2**63 - 1)
    activate: bool = Field(False, description="Activate the new version when the job succeeds.")

    model_config = with_examples(
        {
            "bridge_id": DEFAULT_BRIDGE_ID,
            "plan": "envelope",
            "n_samples": 1200,
            "seed": 0,
            "activate": False,
        }
    )


class JobOut(BaseModel):
    """State of a retrain job."""

    id: str
    bridge_id: str
    status: JobStatus
    progress: float = Field(description="0 to 1.")
    message: str
    params: dict[str, Any]
    version: str
    metrics: dict[str, Any] | None
    error: str | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
