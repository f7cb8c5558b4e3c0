"""Passage schemas: one evaluated train crossing."""

from __future__ import annotations

import base64
import re
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    StrictBool,
    model_validator,
)
from pydantic_core import PydanticCustomError

from app.schemas.bridges import BRIDGE_ID_PATTERN, DEFAULT_BRIDGE_ID
from app.schemas.common import (
    Range,
    StoredDatetime,
    StrictModel,
    UtcSafeDatetime,
    with_examples,
)
from app.vocab import Verdict

#: Physically possible values of the passage inputs (anything else is refused with 422);
#: the model's validated domain (card feature ranges) is narrower and gives ``unknown``.
PASSAGE_RANGES: dict[str, Range] = {
    "speed_kmh": Range(0, 600, low_open=True),
    "carbody_mass_kg": Range(0, 200_000, low_open=True),
    "elastic_modulus_pa": Range(1e9, 1e12, low_open=True),
    "damping_ratio": Range(0, 0.5, low_open=True, high_open=True),
}
#: Strict JSON numbers (``300`` and ``300.0`` pass, ``"300"`` and ``true`` do not) in range.
SpeedKmh = Annotated[float, Strict(), PASSAGE_RANGES["speed_kmh"]]
CarbodyMassKg = Annotated[float, Strict(), PASSAGE_RANGES["carbody_mass_kg"]]
ElasticModulusPa = Annotated[float, Strict(), PASSAGE_RANGES["elastic_modulus_pa"]]
DampingRatio = Annotated[float, Strict(), PASSAGE_RANGES["damping_ratio"]]

#: Physically possible measured responses (SI units). A maximum of an absolute value is > 0;
#: below 1e-9 (1 nm, 1e-9 m/s^2) it is under any sensor's resolution, and the log-scale noise
#: (a / y)^2 of docs/monitoring.md stays finite.
MEASURED_RANGES: dict[str, Range] = {
    "max_midspan_displacement_m": Range(1e-9, 1),
    "max_deck_acceleration_m_s2": Range(1e-9, 1000),
    "max_wheel_unloading_rate": Range(1e-9, 10),
    "max_derailment_coefficient": Range(1e-9, 10),
    "max_carbody_vertical_acceleration_m_s2": Range(1e-9, 1000),
    "max_carbody_lateral_acceleration_m_s2": Range(1e-9, 1000),
}


def _measured(name: str, what: str) -> Any:
    return Field(None, description=f"Measured {what}, in {MEASURED_RANGES[name].text()}.")


class MeasuredResponses(StrictModel):
    """Responses the bridge's sensors measured during the passage (SI units, at least one)."""

    max_midspan_displacement_m: Annotated[
        float, Strict(), MEASURED_RANGES["max_midspan_displacement_m"]
    ] | None = _measured("max_midspan_displacement_m", "max mid-span displacement, m")
    max_deck_acceleration_m_s2: Annotated[
        float, Strict(), MEASURED_RANGES["max_deck_acceleration_m_s2"]
    ] | None = _measured("max_deck_acceleration_m_s2", "max deck acceleration, m/s^2")
    max_wheel_unloading_rate: Annotated[
        float, Strict(), MEASURED_RANGES["max_wheel_unloading_rate"]
    ] | None = _measured("max_wheel_unloading_rate", "max wheel unloading rate, 1")
    max_derailment_coefficient: Annotated[
        float, Strict(), MEASURED_RANGES["max_derailment_coefficient"]
    ] | None = _measured("max_derailment_coefficient", "max derailment coefficient, 1")
    max_carbody_vertical_acceleration_m_s2: Annotated[
        float, Strict(), MEASURED_RANGES["max_carbody_vertical_acceleration_m_s2"]
    ] | None = _measured("max_carbody_vertical_acceleration_m_s2",
                         "max car-body vertical acceleration, m/s^2")
    max_carbody_lateral_acceleration_m_s2: Annotated[
        float, Strict(), MEASURED_RANGES["max_carbody_lateral_acceleration_m_s2"]
    ] | None = _measured("max_carbody_lateral_acceleration_m_s2",
                         "max car-body lateral acceleration, m/s^2")

    @model_validator(mode="after")
    def _at_least_one(self) -> MeasuredResponses:
        if not self.given():
            raise PydanticCustomError("measured_empty", "give at least one measured response")
        return self

    def given(self) -> dict[str, float]:
        """The measured responses given, by output name."""
        return self.model_dump(exclude_none=True)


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
    speed_kmh: SpeedKmh = Field(description="Train speed, km/h, in (0, 600].")
    carbody_mass_kg: CarbodyMassKg | None = Field(
        None, description="Car-body mass, kg, in (0, 200000]; default: mid of training range."
    )
    elastic_modulus_pa: ElasticModulusPa | None = Field(
        None, description="Concrete E, Pa, in (1e9, 1e12]; default: bridge inspection value."
    )
    damping_ratio: DampingRatio | None = Field(
        None, description="Damping ratio, 1, in (0, 0.5); default: bridge inspection value."
    )
    client_passage_id: str | None = Field(
        None,
        min_length=1,
        max_length=128,
        pattern=r"^[A-Za-z0-9._:@/-]+$",
        description="Idempotency key per bridge: a same-body retry gets the stored answer.",
    )
    strict: StrictBool = Field(
        False, description="Refuse (422) inputs outside the model's validated ranges instead "
        "of answering the verdict 'unknown'."
    )
    measured: MeasuredResponses | None = Field(
        None,
        description="Measured responses (SI units): each gets residual and z in the answer, "
        "and feeds the bridge's drift tests and learnt state (docs/monitoring.md).",
    )

    model_config = with_examples(
        _PASSAGE_EXAMPLE,
        {
            **_PASSAGE_EXAMPLE,
            "client_passage_id": "G1234-2026-12-13T08:00Z-measured",
            "measured": {
                "max_midspan_displacement_m": 0.00072,
                "max_deck_acceleration_m_s2": 1.05,
            },
        },
    )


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
    """One predicted response: its distribution for one passage, limit and utilisations.

    One passage's response is lognormal, ``ln y ~ N(mu, sigma^2)``, with ``sigma`` covering the
    track-irregularity scatter and the surrogate's own error; the verdict uses the
    characteristic value (quantile ``characteristic_quantile``), not the expected value.
    """

    name: str
    unit: str
    value: float = Field(
        description="Expected response over track-irregularity samples, in `unit`."
    )
    std: float = Field(
        description="Standard deviation of one passage's response, in `unit`: "
        "exp(mu + sigma^2/2) * sqrt(exp(sigma^2) - 1)."
    )
    interval_90: tuple[float, float] = Field(
        description="[5 %, 95 %] quantiles of one passage's response, in `unit`: "
        "exp(mu -/+ 1.6449 sigma)."
    )
    characteristic_value: float = Field(
        description="Quantile characteristic_quantile of one passage's response: "
        "exp(mu + Phi^-1(q) sigma), in `unit`."
    )
    skill: float = Field(
        description="R^2 of the expected value against held-out single passages (card "
        "metrics.skill; 0 is no better than the constant mean)."
    )
    scatter_cov: float = Field(
        description="Coefficient of variation (1) of the irregularity scatter of one passage "
        "at these inputs: sqrt(exp(sigma_a^2) - 1)."
    )
    surrogate_log_std: float = Field(
        description="The surrogate's own error on the log scale (card sigma_e, 1), included "
        "in std, interval_90 and characteristic_value."
    )
    limit: float | None = Field(description="Code limit in `unit`; null if none applies.")
    limit_basis: str | None = Field(
        description="Where the limit comes from (code clause or admin text); null if no limit."
    )
    utilisation: float | None = Field(
        description="characteristic_value / limit; this one decides the governing criterion "
        "and the verdict."
    )
    expected_utilisation: float | None = Field(
        description="value / limit, the expected passage against the limit (for comparison)."
    )
    measured: float | None = Field(None, description="Measured response, in `unit`.")
    residual: float | None = Field(
        None, description="measured - value, in `unit`; null if not measured."
    )
    z: float | None = Field(
        None,
        description="(ln measured - mu) / sqrt(sigma^2 + sigma_n^2): the residual standardised "
        "by one passage's predictive distribution and the sensor noise sigma_n on the log "
        "scale (docs/monitoring.md); null if not measured.",
    )

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "name": "max_wheel_unloading_rate",
                    "unit": "1",
                    "value": 0.26,
                    "std": 0.11,
                    "interval_90": [0.12, 0.46],
                    "characteristic_value": 0.46,
                    "skill": 0.41,
                    "scatter_cov": 0.42,
                    "surrogate_log_std": 0.05,
                    "limit": 0.6,
                    "limit_basis": "dP/P <= 0.6 (TB 10621)",
                    "utilisation": 0.767,
                    "expected_utilisation": 0.433,
                }
            ]
        }
    )


class PassageOut(BaseModel):
    """The stored, acknowledged evaluation of a passage."""

    id: str
    bridge_id: str
    passed_at: StoredDatetime
    created_at: StoredDatetime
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
        description="unknown if an input lies outside the model's validated domain (never "
        "pass there); else from max_utilisation: pass below WARNING_UTILISATION, warning "
        "below 1, fail at 1 or more."
    )
    verdict_reason: str = Field(description="Why the verdict is what it is, in one sentence.")
    in_domain: bool
    warnings: list[str]
    anomalies: list[str] = Field(
        [], description="Measured responses with |z| above ANOMALY_Z (setting, default 4)."
    )
    monitored: bool = Field(
        False,
        description="The measured responses fed the bridge's drift tests and learnt state: "
        "given, in the validated domain, at the bridge's own E and damping.",
    )
    model_id: str
    model_version: str


class PassageBatchOut(BaseModel):
    """Answers in request order; ``replayed`` counts idempotent repeats."""

    passages: list[PassageOut]
    created: int
    replayed: int


class PassagePage(BaseModel):
    """One page of stored passages in the order asked for; pass ``next_cursor`` (with the
    same filters and order) to continue."""

    items: list[PassageOut]
    next_cursor: str | None


ListFormat = Literal["json", "csv"]
#: Listing order by storage sequence: ``asc`` oldest first (default), ``desc`` newest first.
ListOrder = Literal["asc", "desc"]

#: Largest row number a cursor may carry (a signed 64-bit SQL integer).
MAX_CURSOR_SEQ = 2**63 - 1
#: ``s<seq>``: a position in storage order; ``t<passed_at in µs since 1970>.<seq>``: a
#: position in passage-time order (listings filtered by time, verdict or criterion).
_CURSOR = re.compile(r"(?:s|t(0|[1-9][0-9]{0,17})\.)(0|[1-9][0-9]{0,18})")
CURSOR_MESSAGE = "not a cursor issued by this service"
#: Position after which a page continues: (passed_at in µs since 1970 or None in storage
#: order, seq).
CursorPosition = tuple[int | None, int]


def encode_cursor(seq: int, passed_at_us: int | None = None) -> str:
    """Opaque cursor for the rows after ``seq`` (storage order) or after
    ``(passed_at_us, seq)`` (passage-time order), in the listing's direction."""
    raw = f"s{seq}" if passed_at_us is None else f"t{passed_at_us}.{seq}"
    return base64.urlsafe_b64encode(raw.encode()).decode().rstrip("=")


def decode_cursor(cursor: str) -> CursorPosition:
    """Inverse of :func:`encode_cursor`.

    Raises
    ------
    PydanticCustomError
        Not a cursor this service issued: not ``s<seq>`` or ``t<µs>.<seq>`` in base64, or a
        number not an ASCII decimal in [0, 2**63 - 1] (larger ones overflow a SQL integer).
    """
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)).decode("ascii")
    except (ValueError, UnicodeDecodeError):
        raw = ""
    match = _CURSOR.fullmatch(raw)
    if match is None or any(int(g) > MAX_CURSOR_SEQ for g in match.groups() if g):
        raise PydanticCustomError("cursor_invalid", CURSOR_MESSAGE)
    return (int(match[1]) if match[1] is not None else None), int(match[2])


def _check_cursor(cursor: str) -> str:
    decode_cursor(cursor)
    return cursor


#: The ``cursor`` query parameter, checked while the request is validated (a bad one is a
#: 422 naming ``query.cursor``, also before a CSV stream starts).
Cursor = Annotated[str, AfterValidator(_check_cursor)]

#: A passage id as answered (``id``): 32 lowercase hex digits.
PASSAGE_ID_PATTERN = r"^[0-9a-f]{32}$"
