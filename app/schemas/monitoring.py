"""Monitoring schemas: the learnt state of a bridge, its adoptions, drift tests and alerts."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from app.schemas.common import StoredDatetime, StrictModel, with_examples

AlertStatus = Literal["open", "acknowledged"]


class ParameterEstimate(BaseModel):
    """Posterior of one state parameter (SI units), with the prior it started from."""

    mean: float
    std: float = Field(description="Total: the passages' statistics and the model error.")
    ci95: tuple[float, float] = Field(description="Central 95 % credible interval.")
    statistical_std: float = Field(
        description="From the passages alone; shrinks like 1/sqrt(n_passages)."
    )
    model_error_std: float = Field(
        description="Floor from the surrogate's own error (systematic for the bridge: more "
        "passages do not reduce it; docs/monitoring.md)."
    )
    prior_mean: float = Field(description="Prior (the inspected state, truncated to the grid).")
    prior_std: float
    identified: bool = Field(
        description="The data narrowed the prior: posterior std below 0.7 x prior std."
    )
    at_domain_boundary: bool = Field(
        description="The 95 % interval reaches the edge of the model's validated range: the "
        "state may lie outside it, where the surrogate cannot tell."
    )


class DriftTestOut(BaseModel):
    """Two-sided CUSUM of one output's z (docs/monitoring.md)."""

    output: str
    upper: float = Field(description="S+ (responses above the model), units of z.")
    lower: float = Field(description="S- (responses below the model), units of z.")
    reference: float = Field(description="k, units of z.")
    threshold: float = Field(description="h: an alert is raised when S+ or S- exceeds it.")
    n_passages: int
    last_z: float | None


class StateValues(BaseModel):
    """An inspected state: E and damping with their standard deviations."""

    elastic_modulus_pa: float
    elastic_modulus_std_pa: float
    damping_ratio: float
    damping_ratio_std: float


class AdoptionOut(BaseModel):
    """A learnt state made the bridge's inspected state."""

    id: str
    adopted_at: StoredDatetime
    model_version: str
    n_passages: int
    previous: StateValues
    adopted: StateValues
    note: str | None


class StateOut(BaseModel):
    """The bridge's state learnt from measured passages since ``epoch_started_at``."""

    bridge_id: str
    model_id: str
    epoch_started_at: StoredDatetime = Field(
        description="Start of the accumulation: last adoption, or first passage of the model."
    )
    n_passages: int = Field(description="Measured passages in the posterior.")
    updated_at: StoredDatetime | None = Field(description="When the last of them was stored.")
    elastic_modulus_pa: ParameterEstimate
    damping_ratio: ParameterEstimate
    drift_tests: list[DriftTestOut]
    open_alerts: int
    adoptions: list[AdoptionOut] = Field(description="Every adoption, newest first.")


class AdoptIn(StrictModel):
    """Make the learnt state the bridge's inspected state (admin)."""

    note: str | None = Field(None, max_length=1000, description="Why, for the record.")

    model_config = with_examples({"note": "confirmed by the 2026-12 load test"})


class AlertOut(BaseModel):
    """A drift test that crossed its threshold."""

    id: str
    bridge_id: str
    output: str
    direction: Literal["upper", "lower"] = Field(
        description="upper: responses above the model (e.g. stiffness loss); lower: below."
    )
    statistic: float = Field(description="The CUSUM statistic that crossed, units of z.")
    threshold: float
    passage_id: str = Field(description="Passage at which it crossed.")
    passed_at: StoredDatetime
    raised_at: StoredDatetime
    n_crossings: int = Field(description="Crossings while open (the test restarts at each).")
    last_passage_id: str
    last_crossed_at: StoredDatetime
    status: AlertStatus
    acknowledged_at: StoredDatetime | None
    acknowledgement_note: str | None


class AcknowledgeIn(StrictModel):
    """Acknowledge an alert (admin); a later crossing opens a new one."""

    note: str | None = Field(None, max_length=1000)

    model_config = with_examples({"note": "sensor recalibrated on 2026-12-16"})
