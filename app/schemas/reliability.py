"""Reliability, sensitivity and speed-limit schemas (``docs/reliability.md``)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field, model_validator

from app.schemas.bridges import BRIDGE_ID_PATTERN, DEFAULT_BRIDGE_ID
from app.schemas.common import StrictModel, with_examples
from app.schemas.exceedance import PRESET_DESCRIPTION, Distribution, Preset
from app.vocab import FeatureName, OutputName

Method = Literal[
    "auto", "crude_monte_carlo", "form", "sorm", "importance_sampling", "subset_simulation"
]
_PRESET = PRESET_DESCRIPTION
_VARIABLES = "Per-feature override of the preset's distribution (SI units, speed km/h)."


class ReliabilityIn(StrictModel):
    """Probability that a criterion (or any) is exceeded, per passage and over a period."""

    bridge_id: str = Field(pattern=BRIDGE_ID_PATTERN)
    criterion: OutputName | Literal["all"] = Field(
        "all", description="One response the model predicts, or 'all' (each, and the system)."
    )
    limit: float | None = Field(
        None, gt=0, le=1e6,
        description="Override of the bridge's limit, in the response's unit; one criterion only.",
    )
    method: Method = Field(
        "auto",
        description="'auto': FORM first, then crude Monte Carlo where it reaches target_cov "
        "within the budget, else importance sampling around the design point.",
    )
    target_cov: float = Field(0.05, ge=0.005, le=0.5, description="Wanted CoV of P (1).")
    max_evaluations: int = Field(
        2_000_000, ge=1000, le=50_000_000, description="Surrogate evaluations per criterion."
    )
    preset: Preset = Field("bridge", description=_PRESET)
    variables: dict[FeatureName, Distribution] = Field(
        default_factory=dict, description=_VARIABLES
    )
    include_irregularity_scatter: bool = Field(
        True, description="One passage's response is lognormal around the prediction."
    )
    passages_per_year: float | None = Field(
        None, gt=0, le=1e7, description="Train passages a year, for the period probability."
    )
    years: float = Field(1.0, gt=0, le=200, description="Reference period, years.")
    strict: bool = Field(
        False,
        description="Refuse (422) when more than 1 % of the input probability lies outside "
        "the model's validated domain.",
    )
    seed: int | None = Field(None, ge=0, le=2**63 - 1)

    @model_validator(mode="after")
    def _limit_needs_one(self) -> ReliabilityIn:
        if self.limit is not None and self.criterion == "all":
            raise ValueError("limit: an override needs one criterion, not 'all'")
        return self

    model_config = with_examples(
        {"bridge_id": DEFAULT_BRIDGE_ID, "criterion": "all", "passages_per_year": 36500,
         "years": 1, "seed": 0},
        {"bridge_id": DEFAULT_BRIDGE_ID, "criterion": "max_midspan_displacement_m",
         "limit": 0.0012, "method": "importance_sampling", "seed": 0},
    )


class ProbabilityInterval(BaseModel):
    """95 % interval of the estimate."""

    low: float
    high: float
    level: float
    method: str


class PeriodOut(BaseModel):
    """Probability of at least one exceedance in the period, passages sharing the state."""

    passages_per_year: float
    years: float
    n_passages: float
    probability: float
    reliability_index: float | None
    limit_state_class: str = Field(description="ULS, SLS or comfort (docs/reliability.md).")
    target_reliability_index: float | None = Field(
        description="EN 1990 target over the period; null for comfort (none set)."
    )
    target_basis: str
    meets_target: bool | None


class CriterionReliability(BaseModel):
    """One criterion's answer; ``probability`` is per passage."""

    criterion: str
    unit: str
    limit: float
    limit_basis: str
    probability: float
    cov: float | None = Field(description="CoV of the estimate; null for FORM and SORM.")
    confidence_interval: ProbabilityInterval | None
    reliability_index: float | None
    method: str
    n_evaluations: int
    design_point: dict[str, float] | None = Field(
        description="Most probable exceedance point, physical units (speed km/h); "
        "passage_scatter is the standard normal score of the passage's scatter."
    )
    design_point_in_domain: bool | None
    importance_factors: dict[str, float] | None = Field(
        description="FORM alpha_i^2 (sum 1): the share of each variable in beta."
    )
    form_reliability_index: float | None
    converged: bool
    period: PeriodOut | None
    notes: list[str]
    elapsed_s: float


class SystemReliability(BaseModel):
    """That one passage exceeds any criterion: the simple bounds (max <= P <= sum) and an
    estimate with the criteria's scatters independent given the inputs (the surrogate does not
    model them jointly; they share the irregularity sample, so the truth lies nearer the lower
    bound)."""

    probability: float = Field(
        description="Quadrature of E_x[1 - prod_i P(criterion i safe | x)] (independent "
        "scatters given the inputs)."
    )
    probability_lower: float
    probability_upper: float
    reliability_index: float | None = Field(description="Of `probability`.")
    period_probability_lower: float | None
    period_probability_upper: float | None


class ReliabilityOut(BaseModel):
    """Reliability of the bridge's criteria under the stated input distributions."""

    bridge_id: str
    model_id: str
    model_version: str
    preset: str
    distributions: dict[str, dict[str, float | str | None]]
    truncated_mass: dict[str, float] = Field(
        description="Probability cut off by the physical range, per variable."
    )
    irregularity_scatter_included: bool
    out_of_domain_fraction: float = Field(
        description="Input probability outside the model's validated feature ranges."
    )
    results: list[CriterionReliability]
    system: SystemReliability | None
    warnings: list[str]
    seed: int | None
    n_evaluations: int
    elapsed_s: float


class SensitivityIn(StrictModel):
    """Sobol indices of one passage's response on the surrogate."""

    bridge_id: str = Field(pattern=BRIDGE_ID_PATTERN)
    response: OutputName = "max_midspan_displacement_m"
    preset: Preset = Field("bridge", description=_PRESET)
    variables: dict[FeatureName, Distribution] = Field(
        default_factory=dict, description=_VARIABLES
    )
    include_irregularity_scatter: bool = True
    n_samples: int = Field(
        8192, ge=256, le=131_072,
        description="Base sample size N; N x (variables + 2) evaluations, capped by settings.",
    )
    n_bootstrap: int = Field(200, ge=20, le=2000)
    seed: int | None = Field(None, ge=0, le=2**63 - 1)

    model_config = with_examples({"bridge_id": DEFAULT_BRIDGE_ID, "seed": 0})


class SobolIndex(BaseModel):
    """An index with its 95 % bootstrap interval."""

    estimate: float
    low: float
    high: float


class VariableSensitivity(BaseModel):
    """First-order and total Sobol indices of one variable."""

    first_order: SobolIndex
    total: SobolIndex


class SensitivityOut(BaseModel):
    """Sobol indices of ``response`` (output units)."""

    bridge_id: str
    response: str
    unit: str
    mean: float
    variance: float
    indices: dict[str, VariableSensitivity]
    distributions: dict[str, dict[str, float | str | None]]
    n_evaluations: int
    seed: int | None
    elapsed_s: float
    model_id: str
    model_version: str


class SpeedCurve(BaseModel):
    """One criterion's period reliability index at each speed step."""

    criterion: str
    limit: float
    limit_state_class: str
    target_reliability_index: float | None
    max_speed_kmh: float | None = Field(
        description="Highest step such that every step from the lowest validated one up to it "
        "meets the target; null if the lowest fails or there is no target (comfort)."
    )
    reliability_index: list[float | None]


class SpeedLimitsOut(BaseModel):
    """Speed restriction for the bridge's state over one year."""

    bridge_id: str
    passages_per_year: float
    years: float
    speeds_kmh: list[float]
    speed_limit_kmh: float | None
    governing_criterion: str | None
    limited_by_domain: bool = Field(
        description="True when every validated speed meets every target: the real limit may "
        "be higher, the model cannot say."
    )
    criteria: list[SpeedCurve]
    notes: list[str]
    model_id: str
    model_version: str
    elapsed_s: float
