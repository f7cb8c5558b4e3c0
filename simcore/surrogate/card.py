"""The model card (``card.json``): one typed schema, written by simcore and read by app.

These pydantic models are the single definition. ``app`` must not import simcore, so it
validates cards against ``app/model_card.schema.json``, the JSON Schema of
:class:`ModelCard` (``python -m simcore card-schema`` writes it; a test checks the committed
file equals :func:`card_json_schema`). ``docs/model_artifact.md`` explains every key.
"""

from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from simcore.vocabulary import FeatureName, OutputName

#: Version of this schema; app refuses cards of another version.
CARD_SCHEMA_VERSION = 2
ReferenceName = Literal["static_deflection", "static_acceleration", "none"]
SLUG = r"^[a-z0-9][a-z0-9_.-]{0,63}$"


class _Card(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class FeatureRange(_Card):
    """One input and the range the model was validated on (raw SI units)."""

    name: FeatureName
    unit: str
    min: float
    max: float

    @model_validator(mode="after")
    def _ordered(self) -> FeatureRange:
        if not self.min < self.max:
            raise ValueError(f"feature {self.name}: min {self.min} must be below max {self.max}")
        return self


class HeldOutMetrics(_Card):
    """Accuracy of one output on data the model did not see.

    ``skill`` is :math:`R^2` of the expected value against the observed single passages
    (1 - MSE / variance: 0 is no better than the constant mean); ``coverage_90`` the share of
    observations inside the predicted 90 % interval of one passage.
    """

    n: int = Field(ge=1)
    mean_abs_rel_error: float = Field(ge=0)
    max_abs_rel_error: float = Field(ge=0)
    rmse: float = Field(ge=0)
    skill: float = Field(le=1)
    coverage_90: float = Field(ge=0, le=1)


class OutputCard(_Card):
    """One output: unit, normalisation, the surrogate's own error and its held-out metrics."""

    name: OutputName
    unit: str
    reference: ReferenceName
    surrogate_log_std: float = Field(ge=0, description="sigma_e, log scale")
    metrics: HeldOutMetrics


class OnnxOutputs(_Card):
    """Names of the graph's ``[N, k]`` outputs."""

    expected: str = "responses"
    log_location: str = "log_location"
    log_scale_passage: str = "log_scale_passage"
    log_scale: str = "log_scale"


class OnnxInfo(_Card):
    """The graph file and its signature."""

    file: str = Field(pattern=r"^[A-Za-z0-9_.-]+\.onnx$")
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    input_name: str
    outputs: OnnxOutputs
    opset: int = Field(ge=17)


class DatasetInfo(_Card):
    """A dataset the model was trained or checked on."""

    file: str
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    n_samples: int = Field(ge=1)
    plan: str | None
    seed: int | None


class TrainerInfo(_Card):
    """Trainer name and hyper-parameters (JSON values)."""

    name: str
    hyperparameters: dict[str, Any]


class GateThresholds(_Card):
    """What a model must reach on the validation set to be activated."""

    max_displacement_mean_abs_rel_error: float = Field(gt=0)
    coverage_90_min: float = Field(ge=0, le=1)
    coverage_90_max: float = Field(ge=0, le=1)
    min_displacement_skill: float = Field(le=1)
    max_worse_than_active: float = Field(ge=0, description="relative, on the displacement error")
    min_validation_samples: int = Field(ge=1)


class GateResult(_Card):
    """The activation gate's verdict on a fresh validation campaign."""

    passed: bool
    checked_at: str
    validation: DatasetInfo
    thresholds: GateThresholds
    metrics: dict[str, HeldOutMetrics]
    active_model: str | None
    active_metrics: dict[str, HeldOutMetrics] | None
    reasons: list[str]


class PhysicsInfo(_Card):
    """Closed-form constants of :class:`~simcore.surrogate.physics.PhysicsScaling`."""

    frequency_coeff: float = Field(gt=0, description="f1 = c sqrt(E), Hz Pa^-1/2")
    car_length_m: float = Field(gt=0)
    static_coeff: float = Field(gt=0, description="delta_st = c (Mc + Mu) / E, m Pa/kg")
    unsprung_mass_kg: float = Field(ge=0)


class ModelCard(_Card):
    """``card.json`` of one model version (``docs/model_artifact.md``)."""

    schema_version: Literal[2]
    bridge_id: str = Field(pattern=SLUG)
    version: str = Field(pattern=SLUG)
    created_at: str
    simcore_version: str
    description: str
    features: list[FeatureRange] = Field(min_length=1)
    outputs: list[OutputCard] = Field(min_length=1)
    physics: PhysicsInfo
    onnx: OnnxInfo
    dataset: DatasetInfo
    trainer: TrainerInfo
    bridge: dict[str, float | int | str | bool | None]
    irregularity: dict[str, float | int | str | None]
    gate: GateResult | None

    @field_validator("features", "outputs")
    @classmethod
    def _unique_names(cls, value: list[Any]) -> list[Any]:
        names = [entry.name for entry in value]
        if len(set(names)) != len(names):
            raise ValueError(f"names repeat: {names}")
        return value

    def to_json(self) -> str:
        """Canonical text of the card (indent 2, trailing newline)."""
        return json.dumps(self.model_dump(mode="json"), indent=2, allow_nan=False) + "\n"


def card_json_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of :class:`ModelCard`, as app validates cards with it."""
    schema = ModelCard.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$comment"] = ("Generated from simcore.surrogate.card.ModelCard by "
                          "`python -m simcore card-schema`; do not edit by hand.")
    return schema


__all__ = [
    "CARD_SCHEMA_VERSION",
    "DatasetInfo",
    "FeatureName",
    "FeatureRange",
    "GateResult",
    "GateThresholds",
    "HeldOutMetrics",
    "ModelCard",
    "OnnxInfo",
    "OnnxOutputs",
    "OutputCard",
    "OutputName",
    "PhysicsInfo",
    "TrainerInfo",
    "card_json_schema",
]
