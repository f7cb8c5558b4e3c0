"""Passage schemas: one evaluated train crossing."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from app.schemas.bridges import BRIDGE_ID_PATTERN, DEFAULT_BRIDGE_ID
from app.schemas.common import StrictModel, UtcSafeDatetime, with_examples
from app.vocab import Verdict

#: Hard cap of the batch schema; the settings may lower it.
BATCH_SCHEMA_MAX = 1000

_PASSAGE_EXAMPLE = {
    "bridge_id": DEFAULT_BRIDGE_ID,
    "passed_at": "2026-12-13T08:00:00Z",
    "speed_kmh": 300.0,
    "carbody_mass_kg": 44000.0,
    "client_passage_id": "G1234-2026-12-13T08:00Z",
}


class PassageIn(StrictModel):
    """One train passage to evaluate and log."""

    bridge_id: str = Field(pattern=BRIDGE_ID_PATTERN)
    passed_at: UtcSafeDatetime | None = Field(
        None,
        description="Time of the passage (ISO 8601 with zone), between 1970-01-01T00:00:00Z "
        "and 9999-12-30T23:59:59Z after conversion to UTC; default: time received.",
    )
    speed_kmh: float = Field(gt=0, le=600, description="Train speed, km/h.")
    carbody_mass_kg: float | None = Field(
        None, gt=0, le=200_000, description="Car-body mass, kg; default: mid of training range."
    )
    elastic_modulus_pa: float | None = Field(
        None, gt=1e9, le=1e12, description="Concrete E, Pa; default: bridge inspection value."
    )
    damping_ratio: float | None = Field(
        None, gt=0, lt=0.5, description="Damping ratio, 1; default: bridge inspection value."
    )
    client_passage_id: str | None = Field(
        None,
        min_length=1,
        max_length=128,
        pattern=r"^[A-Za-z0-9._:@/-]+$",
        description="Idempotency key per bridge: a same-body retry gets the stored answer.",
    )
    strict: bool = Field(False, description="Refuse (422) inputs outside the training ranges.")

    model_config = with_examples(_PASSAGE_EXAMPLE)


class PassageBatchIn(StrictModel):
    """Up to 1000 passages evaluated and stored in one transaction."""

    passages: list[PassageIn] = Field(min_length=1, max_length=BATCH_SCHEMA_MAX)

    model_config = with_examples(
        {
            "passages": [
                {"bridge_id": DEFAULT_BRIDGE_ID, "speed_kmh": 295.0},
                {"bridge_id": DEFAULT_BRIDGE_ID, "speed_kmh": 305.0},
            ]
        }
    )


class ResponseValue(BaseModel):
    """One predicted response: expected value, characteristic value, limit, utilisations.

    The surrogate predicts the mean over track-irregularity samples; one passage
    scatters around it with the card's CoV, so the verdict uses the characteristic
    value (the ``characteristic_quantile`` of a normal scatter), not the mean.
    """

    name: str
    unit: str
    value: float = Field(
        description="Surrogate prediction: the expected response over track-irregularity "
        "samples, in `unit`."
    )
    scatter_cov: float | None = Field(
        description="Passage-to-passage coefficient of variation (1) from the model card "
        "(irregularity seeds); null if the card has none."
    )
    characteristic_value: float = Field(
        description="value * (1 + k * scatter_cov) with k = Phi^-1(characteristic_quantile), "
        "assuming a normal scatter; equals value when scatter_cov is null."
    )
    limit: float | None = Field(description="Code limit in `unit`; null if none applies.")
    utilisation: float | None = Field(
        description="characteristic_value / limit; this one decides the governing criterion "
        "and the verdict."
    )
    expected_utilisation: float | None = Field(
        description="value / limit, the expected passage against the limit (for comparison)."
    )

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "name": "max_wheel_unloading_rate",
                    "unit": "1",
                    "value": 0.26,
                    "scatter_cov": 0.424,
                    "characteristic_value": 0.441,
                    "limit": 0.6,
                    "utilisation": 0.735,
                    "expected_utilisation": 0.433,
                }
            ]
        }
    )


class PassageOut(BaseModel):
    """The stored, acknowledged evaluation of a passage."""

    id: str
    bridge_id: str
    passed_at: datetime
    created_at: datetime
    client_passage_id: str | None
    inputs: dict[str, float] = Field(description="Surrogate features used, card order, SI units.")
    responses: list[ResponseValue]
    characteristic_quantile: float = Field(
        description="Quantile q of one passage's response behind every characteristic_value "
        "(setting CHARACTERISTIC_QUANTILE)."
    )
    governing_criterion: str | None = Field(
        description="Response with the largest (characteristic) utilisation."
    )
    max_utilisation: float | None = Field(description="utilisation of the governing criterion.")
    verdict: Verdict = Field(
        description="From max_utilisation: pass below WARNING_UTILISATION, warning below 1, "
        "fail at 1 or more."
    )
    in_domain: bool
    warnings: list[str]
    model_id: str
    model_version: str


class PassageBatchOut(BaseModel):
    """Answers in request order; ``replayed`` counts idempotent repeats."""

    passages: list[PassageOut]
    created: int
    replayed: int


class PassagePage(BaseModel):
    """One page of stored passages, oldest first; pass ``next_cursor`` to continue."""

    items: list[PassageOut]
    next_cursor: str | None


ListFormat = Literal["json", "csv"]
