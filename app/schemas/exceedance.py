"""Exceedance query schemas: Monte Carlo through the surrogate."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import FastAPI
from pydantic import BaseModel, Field, model_validator

from app.schemas.bridges import BRIDGE_ID_PATTERN, DEFAULT_BRIDGE_ID
from app.schemas.common import StrictModel, with_examples
from app.vocab import FeatureName, OutputName


class Normal(StrictModel):
    """Normal distribution (mean, std in the variable's unit)."""

    distribution: Literal["normal"]
    mean: float = Field(ge=-1e13, le=1e13)
    std: float = Field(gt=0, le=1e13)


class TruncatedNormal(StrictModel):
    """Normal truncated to [low, high] (either bound optional)."""

    distribution: Literal["truncated_normal"]
    mean: float = Field(ge=-1e13, le=1e13)
    std: float = Field(gt=0, le=1e13)
    low: float | None = Field(None, ge=-1e13, le=1e13)
    high: float | None = Field(None, ge=-1e13, le=1e13)

    @model_validator(mode="after")
    def _bounds(self) -> TruncatedNormal:
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ValueError("low must be < high")
        for bound, side in ((self.low, 1.0), (self.high, -1.0)):
            if bound is not None and side * (bound - self.mean) / self.std > 30:
                raise ValueError("truncation leaves no probability mass (bound > 30 std away)")
        return self


class Uniform(StrictModel):
    """Uniform on [low, high]."""

    distribution: Literal["uniform"]
    low: float = Field(ge=-1e13, le=1e13)
    high: float = Field(ge=-1e13, le=1e13)

    @model_validator(mode="after")
    def _bounds(self) -> Uniform:
        if not self.low < self.high:
            raise ValueError("low must be < high")
        return self


class LogNormal(StrictModel):
    """Lognormal given by the mean and std of the variable itself (not of its log)."""

    distribution: Literal["lognormal"]
    mean: float = Field(gt=0, le=1e13)
    std: float = Field(gt=0, le=1e13)


class Fixed(StrictModel):
    """A deterministic value."""

    distribution: Literal["fixed"]
    value: float = Field(ge=-1e13, le=1e13)


Distribution = Annotated[
    Normal | TruncatedNormal | Uniform | LogNormal | Fixed, Field(discriminator="distribution")
]

#: Paper Table 3 (damping truncated to > 0).
TABLE3: dict[str, Normal | TruncatedNormal | Uniform | LogNormal | Fixed] = {
    "elastic_modulus_pa": Normal(distribution="normal", mean=3.45e10, std=2.76e9),
    "damping_ratio": TruncatedNormal(
        distribution="truncated_normal", mean=0.02, std=0.003, low=0.0
    ),
    "carbody_mass_kg": Uniform(distribution="uniform", low=40_000.0, high=48_000.0),
    "speed_kmh": Normal(distribution="normal", mean=300.0, std=5.0),
}

#: Where the default input distributions come from (``docs/reliability.md``).
Preset = Literal["bridge", "paper_table3"]
PRESET_DESCRIPTION = (
    "'bridge' (default): E and damping Normal(the bridge's inspected value, its std), speed "
    "Normal(300, 5) km/h and car-body mass Uniform(40, 48) t (the paper's train); "
    "'paper_table3': the paper's Table 3 for all four."
)

DEFAULT_QUANTILES = (0.001, 0.01, 0.05, 0.5, 0.95, 0.99, 0.999, 0.999999)


class ExceedanceIn(StrictModel):
    """Probability that ``response`` exceeds its limit under random inputs."""

    bridge_id: str = Field(pattern=BRIDGE_ID_PATTERN)
    response: OutputName = "max_midspan_displacement_m"
    limit: float | None = Field(
        None, gt=0, le=1e6, description="Override of the bridge's limit, in the response's unit."
    )
    preset: Preset = Field("bridge", description=PRESET_DESCRIPTION)
    variables: dict[FeatureName, Distribution] = Field(
        default_factory=dict, description="Per-feature override of the preset's distribution."
    )
    n_samples: int = Field(
        1_000_000, ge=1000, le=50_000_000,
        description="Monte Carlo samples; at most this server's MAX_EXCEEDANCE_SAMPLES (the "
        "maximum shown here), by default 1000000 or that cap if lower.",
    )
    include_irregularity_scatter: bool = Field(
        True,
        description="Draw one passage per sample from the model's lognormal predictive "
        "distribution (irregularity scatter and surrogate error), so P is the probability "
        "that one passage exceeds the limit; false samples the expected response only (the "
        "paper's approach).",
    )
    seed: int | None = Field(None, ge=0, le=2**63 - 1)
    n_bins: int = Field(50, ge=5, le=500)
    quantiles: list[float] = Field(
        default_factory=lambda: list(DEFAULT_QUANTILES), min_length=1, max_length=50
    )

    @model_validator(mode="after")
    def _quantiles(self) -> ExceedanceIn:
        if not all(0.0 <= q <= 1.0 for q in self.quantiles):
            raise ValueError("quantiles must lie in [0, 1]")
        return self

    model_config = with_examples(
        {
            "bridge_id": DEFAULT_BRIDGE_ID,
            "response": "max_midspan_displacement_m",
            "n_samples": 1_000_000,
            "seed": 0,
            "include_irregularity_scatter": True,
            "variables": {"speed_kmh": {"distribution": "normal", "mean": 300, "std": 5}},
        }
    )


class Interval(BaseModel):
    """Confidence interval of the exceedance probability."""

    low: float
    high: float
    level: float
    method: str
    one_sided: bool


class Histogram(BaseModel):
    """Histogram of the sampled response: ``len(edges) == len(counts) + 1``."""

    edges: list[float]
    counts: list[int]


class ExceedanceOut(BaseModel):
    """Monte-Carlo estimate of P(response > limit).

    With ``irregularity_scatter_included`` the sampled response is one passage (lognormal
    around the prediction, irregularity scatter and surrogate error), otherwise the
    surrogate's expected response.
    """

    bridge_id: str
    response: str
    unit: str
    limit: float
    n_samples: int
    n_exceedances: int
    probability: float
    confidence_interval: Interval
    reliability_index: float | None
    reliability_index_is_bound: bool
    statement: str
    mean: float | None
    std: float | None
    max: float | None
    quantiles: dict[str, float]
    histogram: Histogram
    out_of_domain_fraction: float
    irregularity_scatter_included: bool = Field(
        description="True if every sample is one passage drawn from lognormal(mu, sigma) at "
        "the sampled inputs; false if it is the expected response."
    )
    irregularity_scatter_cov: float = Field(
        description="Mean over the samples of the passage-to-passage CoV (1) of the response, "
        "sqrt(exp(sigma_a^2) - 1)."
    )
    surrogate_log_std: float = Field(
        description="The surrogate's own error sigma_e (log scale, 1) from the card; part of "
        "sigma when the scatter is included."
    )
    warnings: list[str]
    distributions: dict[str, dict[str, float | str | None]]
    preset: str
    seed: int | None
    elapsed_s: float
    model_id: str
    model_version: str


#: Request fields bounded by the setting ``max_exceedance_samples``: (schema, field).
SAMPLE_CAPPED_FIELDS = (("ExceedanceIn", "n_samples"), ("ReliabilityIn", "max_evaluations"))


def document_sample_cap(app: FastAPI, cap: int) -> None:
    """Show this server's sample cap as the OpenAPI ``maximum`` of the fields in
    :data:`SAMPLE_CAPPED_FIELDS` (the models carry only the hard bound 5e7)."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        spec = build()
        schemas = spec.get("components", {}).get("schemas", {})
        for model, field in SAMPLE_CAPPED_FIELDS:
            prop = schemas.get(model, {}).get("properties", {}).get(field)
            if prop is not None:
                prop["maximum"] = cap
        return spec

    app.openapi = openapi  # type: ignore[method-assign]
