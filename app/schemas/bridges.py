"""Bridge schemas: span (one, or 2-3 of a continuous girder), inspection values and their
uncertainty, cross-section properties, code limits and bases.

The bridge properties are simcore's ``BridgeConfig`` (``simcore/config.py``) with the same
names, defaults (the paper's 23.1 m girder) and ranges, copied here because the service never
imports simcore; ``tests/app/test_vocabulary.py`` checks both sides agree. The standard
deviations of the inspected E and damping (``STATE_STD_RANGES``) are the service's own, not
simcore's. Request numbers are strict JSON numbers: ``300`` and ``300.0`` pass, ``"300"`` and
``true`` are refused, and so are non-finite values.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import (
    BaseModel,
    Field,
    Strict,
    StringConstraints,
    ValidationInfo,
    computed_field,
    field_validator,
)
from pydantic_core import PydanticCustomError

from app.limits import DEFAULT_LIMITS, LIMIT_BOUNDS
from app.schemas.common import Range, StoredDatetime, StrictModel, with_examples

#: Id of the bridge registered at start-up (the paper's 23.1 m simply supported girder).
DEFAULT_BRIDGE_ID = "paper-23m"
BRIDGE_ID_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,63}$"

#: Most spans of a continuous girder (simcore's ``MAX_SPANS``).
MAX_SPANS = 3

#: Allowed range of every scalar bridge property, equal to simcore's ``BridgeConfig`` bounds
#: (each entry of ``spans_m`` lies in the range of ``span_m``).
BRIDGE_RANGES: dict[str, Range] = {
    "span_m": Range(0, 200, low_open=True),
    "elastic_modulus_pa": Range(1e9, 1e12, low_open=True),
    "damping_ratio": Range(0, 0.2, high_open=True),
    "poisson_ratio": Range(0, 0.5, high_open=True),
    "area_m2": Range(0, 100, low_open=True),
    "inertia_vertical_m4": Range(0, 1e4, low_open=True),
    "inertia_lateral_m4": Range(0, 1e4, low_open=True),
    "torsion_constant_m4": Range(0, 1e4, low_open=True),
    "density_kg_m3": Range(0, 1e5, low_open=True),
    "extra_mass_kg_m": Range(0, 1e6),
    "track_eccentricity_m": Range(-20, 20),
    "deck_width_m": Range(0, 100, low_open=True),
    "rail_height_above_shear_centre_m": Range(0, 20),
}

#: Allowed range of the standard deviation of each inspection estimate (not simcore fields:
#: a passage uses one value of E and damping; the std is their uncertainty, the same for every
#: passage). Each must also lie below ``STATE_STD_MAX_FRACTION`` times its mean.
STATE_STD_RANGES: dict[str, Range] = {
    "elastic_modulus_std_pa": Range(0, 1e11, low_open=True),
    "damping_ratio_std": Range(0, 0.05, low_open=True),
}

#: Per std field: the mean it belongs to and its default coefficient of variation (std/mean,
#: the paper's Table 3: E 8 %, damping 15 %).
STATE_STD_OF: dict[str, tuple[str, float]] = {
    "elastic_modulus_std_pa": ("elastic_modulus_pa", 0.08),
    "damping_ratio_std": ("damping_ratio", 0.15),
}

#: A std must be below this fraction of its mean: a Normal(mean, std) state then keeps the
#: mean more than two standard deviations above zero.
STATE_STD_MAX_FRACTION = 0.5


def state_std_error(name: str, std: float, mean: float) -> str | None:
    """Why ``std`` is not a valid value of std field ``name`` for ``mean``, or ``None``.

    The message names the field's range and the bound ``STATE_STD_MAX_FRACTION * mean``, e.g.
    ``Input should be in (0, 0.05] and below 0.5 * damping_ratio = 0.01``.
    """
    allowed = STATE_STD_RANGES[name]
    bound = STATE_STD_MAX_FRACTION * mean
    if allowed.contains(std) and std < bound:
        return None
    mean_name = STATE_STD_OF[name][0]
    return (
        f"Input should be in {allowed.text()} and below {STATE_STD_MAX_FRACTION:g} * "
        f"{mean_name} = {bound:.6g}"
    )


#: Cross-section and mass properties with the paper's values (simcore's defaults); span,
#: E and damping have no default in a request.
SECTION_DEFAULTS: dict[str, float] = {
    "poisson_ratio": 0.2,
    "area_m2": 8.494,
    "inertia_vertical_m4": 6.78,
    "inertia_lateral_m4": 80.296,
    "torsion_constant_m4": 11.5,
    "density_kg_m3": 2500.0,
    "extra_mass_kg_m": 16000.0,
    "track_eccentricity_m": 2.5,
    "deck_width_m": 13.1,
    "rail_height_above_shear_centre_m": 1.3,
}

_R = BRIDGE_RANGES
SpanM = Annotated[float, Strict(), _R["span_m"]]
ElasticModulusPa = Annotated[float, Strict(), _R["elastic_modulus_pa"]]
DampingRatio = Annotated[float, Strict(), _R["damping_ratio"]]
PoissonRatio = Annotated[float, Strict(), _R["poisson_ratio"]]
AreaM2 = Annotated[float, Strict(), _R["area_m2"]]
InertiaVerticalM4 = Annotated[float, Strict(), _R["inertia_vertical_m4"]]
InertiaLateralM4 = Annotated[float, Strict(), _R["inertia_lateral_m4"]]
TorsionConstantM4 = Annotated[float, Strict(), _R["torsion_constant_m4"]]
DensityKgM3 = Annotated[float, Strict(), _R["density_kg_m3"]]
ExtraMassKgM = Annotated[float, Strict(), _R["extra_mass_kg_m"]]
TrackEccentricityM = Annotated[float, Strict(), _R["track_eccentricity_m"]]
DeckWidthM = Annotated[float, Strict(), _R["deck_width_m"]]
RailHeightM = Annotated[float, Strict(), _R["rail_height_above_shear_centre_m"]]
ElasticModulusStdPa = Annotated[float, Strict(), STATE_STD_RANGES["elastic_modulus_std_pa"]]
DampingRatioStd = Annotated[float, Strict(), STATE_STD_RANGES["damping_ratio_std"]]

#: OpenAPI descriptions of the std fields (SI units).
_STD_DESC = {
    "elastic_modulus_std_pa": "Standard deviation of the inspected E, Pa; E is modelled "
    "Normal(mean=elastic_modulus_pa, std) for every passage.",
    "damping_ratio_std": "Standard deviation of the inspected damping ratio, 1; the damping "
    "ratio is modelled with mean damping_ratio and this std for every passage.",
}


def _limit(name: str) -> Range:
    low, high = LIMIT_BOUNDS[name]
    return Range(low, high)


DeflectionRatio = Annotated[float, Strict(), _limit("deflection_ratio")]
DeckAcceleration = Annotated[float, Strict(), _limit("deck_acceleration_m_s2")]
DerailmentCoefficient = Annotated[float, Strict(), _limit("derailment_coefficient")]
WheelUnloadingRate = Annotated[float, Strict(), _limit("wheel_unloading_rate")]
CarbodyVertical = Annotated[float, Strict(), _limit("carbody_vertical_acceleration_m_s2")]
CarbodyLateral = Annotated[float, Strict(), _limit("carbody_lateral_acceleration_m_s2")]
BasisText = Annotated[str, StringConstraints(strip_whitespace=True, min_length=1, max_length=200)]

_D = DEFAULT_LIMITS
_DESC = {
    "deflection_ratio": "Max midspan displacement / span, 1 (TB 10621: L/1600).",
    "deck_acceleration_m_s2": "Deck acceleration, m/s^2 (EN 1990 A2: 5.0 ballastless, "
    "3.5 ballasted).",
    "derailment_coefficient": "Derailment coefficient Q/P limit, 1.",
    "wheel_unloading_rate": "Wheel unloading rate dP/P limit, 1.",
    "carbody_vertical_acceleration_m_s2": "Car-body vertical acceleration, m/s^2.",
    "carbody_lateral_acceleration_m_s2": "Car-body lateral acceleration, m/s^2.",
}


class BridgeLimits(StrictModel):
    """Code limits; utilisation = characteristic response / limit.

    Every limit must lie in its physically sane range (``app.limits.LIMIT_BOUNDS``).
    """

    deflection_ratio: DeflectionRatio = Field(
        _D["deflection_ratio"], description=_DESC["deflection_ratio"]
    )
    deck_acceleration_m_s2: DeckAcceleration = Field(
        _D["deck_acceleration_m_s2"], description=_DESC["deck_acceleration_m_s2"]
    )
    derailment_coefficient: DerailmentCoefficient = Field(
        _D["derailment_coefficient"], description=_DESC["derailment_coefficient"]
    )
    wheel_unloading_rate: WheelUnloadingRate = Field(
        _D["wheel_unloading_rate"], description=_DESC["wheel_unloading_rate"]
    )
    carbody_vertical_acceleration_m_s2: CarbodyVertical = Field(
        _D["carbody_vertical_acceleration_m_s2"],
        description=_DESC["carbody_vertical_acceleration_m_s2"],
    )
    carbody_lateral_acceleration_m_s2: CarbodyLateral = Field(
        _D["carbody_lateral_acceleration_m_s2"],
        description=_DESC["carbody_lateral_acceleration_m_s2"],
    )


class BridgeLimitsPatch(StrictModel):
    """Partial update of the limits; omitted fields keep their value."""

    deflection_ratio: DeflectionRatio | None = None
    deck_acceleration_m_s2: DeckAcceleration | None = None
    derailment_coefficient: DerailmentCoefficient | None = None
    wheel_unloading_rate: WheelUnloadingRate | None = None
    carbody_vertical_acceleration_m_s2: CarbodyVertical | None = None
    carbody_lateral_acceleration_m_s2: CarbodyLateral | None = None


class LimitBasisPatch(StrictModel):
    """Where a limit comes from, e.g. ``"operator rule R-12"``; kept until the limit changes.

    A limit set to a value that is not a code value without a text here gets
    ``"set by admin on <YYYY-MM-DD>"``.
    """

    deflection_ratio: BasisText | None = None
    deck_acceleration_m_s2: BasisText | None = None
    derailment_coefficient: BasisText | None = None
    wheel_unloading_rate: BasisText | None = None
    carbody_vertical_acceleration_m_s2: BasisText | None = None
    carbody_lateral_acceleration_m_s2: BasisText | None = None


#: Default standard deviations of one measured response (docs/monitoring.md): a strain- or
#: displacement-transducer floor of 0.01 mm and an accelerometer floor of 0.01 m/s^2 (0.01 for
#: the dimensionless ratios), each with a 2 % calibration error.
DEFAULT_SENSOR_NOISE: dict[str, dict[str, float]] = {
    "max_midspan_displacement_m": {"absolute": 1e-5, "relative": 0.02},
    "max_deck_acceleration_m_s2": {"absolute": 0.01, "relative": 0.02},
    "max_wheel_unloading_rate": {"absolute": 0.01, "relative": 0.02},
    "max_derailment_coefficient": {"absolute": 0.01, "relative": 0.02},
    "max_carbody_vertical_acceleration_m_s2": {"absolute": 0.01, "relative": 0.02},
    "max_carbody_lateral_acceleration_m_s2": {"absolute": 0.01, "relative": 0.02},
}
NOISE_RANGES = {"absolute": Range(0, 1e3), "relative": Range(0, 1)}


class SensorNoise(StrictModel):
    """Standard deviation of one measurement: sqrt(absolute^2 + (relative * value)^2)."""

    absolute: Annotated[float, Strict(), NOISE_RANGES["absolute"]] = Field(
        description="Absolute standard deviation, in the output's unit, in [0, 1000]."
    )
    relative: Annotated[float, Strict(), NOISE_RANGES["relative"]] = Field(
        description="Relative standard deviation (fraction of the value), 1, in [0, 1]."
    )


class SensorNoisePatch(StrictModel):
    """Sensor noise per output; omitted outputs keep their value (defaults: docs)."""

    max_midspan_displacement_m: SensorNoise | None = None
    max_deck_acceleration_m_s2: SensorNoise | None = None
    max_wheel_unloading_rate: SensorNoise | None = None
    max_derailment_coefficient: SensorNoise | None = None
    max_carbody_vertical_acceleration_m_s2: SensorNoise | None = None
    max_carbody_lateral_acceleration_m_s2: SensorNoise | None = None


class _Section(StrictModel):
    """Cross-section and mass properties (simcore ``BridgeConfig``), paper defaults."""

    poisson_ratio: PoissonRatio = Field(SECTION_DEFAULTS["poisson_ratio"], description="1.")
    area_m2: AreaM2 = Field(SECTION_DEFAULTS["area_m2"], description="Girder area, m^2.")
    inertia_vertical_m4: InertiaVerticalM4 = Field(
        SECTION_DEFAULTS["inertia_vertical_m4"], description="Vertical bending inertia, m^4."
    )
    inertia_lateral_m4: InertiaLateralM4 = Field(
        SECTION_DEFAULTS["inertia_lateral_m4"], description="Lateral bending inertia, m^4."
    )
    torsion_constant_m4: TorsionConstantM4 = Field(
        SECTION_DEFAULTS["torsion_constant_m4"], description="St-Venant torsion constant, m^4."
    )
    density_kg_m3: DensityKgM3 = Field(
        SECTION_DEFAULTS["density_kg_m3"], description="Girder density, kg/m^3."
    )
    extra_mass_kg_m: ExtraMassKgM = Field(
        SECTION_DEFAULTS["extra_mass_kg_m"],
        description="Secondary dead load (track, slab, barriers), kg/m.",
    )
    track_eccentricity_m: TrackEccentricityM = Field(
        SECTION_DEFAULTS["track_eccentricity_m"],
        description="Lateral offset of the loaded track from the girder axis, m.",
    )
    deck_width_m: DeckWidthM = Field(
        SECTION_DEFAULTS["deck_width_m"], description="Deck width, m."
    )
    rail_height_above_shear_centre_m: RailHeightM = Field(
        SECTION_DEFAULTS["rail_height_above_shear_centre_m"],
        description="Rail head height above the girder's shear centre, m.",
    )


class BridgeCreate(_Section):
    """A new bridge (admin); omitted section properties take the paper's values."""

    id: str = Field(pattern=BRIDGE_ID_PATTERN, description="Lower-case slug.")
    name: str = Field(min_length=1, max_length=200)
    spans_m: list[SpanM] | None = Field(
        None,
        min_length=1,
        max_length=MAX_SPANS,
        description="Span lengths of a continuous girder left to right, m: 1 to 3 entries, "
        "each in (0, 200]; give span_m or spans_m. One entry is the same bridge as span_m.",
    )
    span_m: SpanM | None = Field(
        None,
        validate_default=True,
        description="Span of a simply supported girder, m, in (0, 200]; give span_m or "
        "spans_m (null or omitted with 2 or 3 spans).",
    )
    elastic_modulus_pa: ElasticModulusPa = Field(description="Concrete E, Pa.")
    damping_ratio: DampingRatio = Field(description="Structural damping ratio, 1.")
    elastic_modulus_std_pa: ElasticModulusStdPa | None = Field(
        None,
        validate_default=True,
        description=_STD_DESC["elastic_modulus_std_pa"] + " In (0, 1e11] and below 0.5 * "
        "elastic_modulus_pa; omitted or null: 0.08 * elastic_modulus_pa (paper Table 3).",
    )
    damping_ratio_std: DampingRatioStd | None = Field(
        None,
        validate_default=True,
        description=_STD_DESC["damping_ratio_std"] + " In (0, 0.05] and below 0.5 * "
        "damping_ratio; omitted or null: 0.15 * damping_ratio (paper Table 3).",
    )
    limits: BridgeLimits = Field(default_factory=BridgeLimits)
    limit_basis: LimitBasisPatch | None = None
    sensor_noise: SensorNoisePatch | None = Field(
        None, description="Noise of the bridge's sensors per output; omitted: the defaults."
    )

    @field_validator("spans_m", mode="before")
    @classmethod
    def _one_to_three_spans(cls, value: object) -> object:
        """A list of 1 to ``MAX_SPANS`` entries (the entries are checked by their type)."""
        if isinstance(value, list) and not 1 <= len(value) <= MAX_SPANS:
            raise PydanticCustomError(
                "span_count", "Input should list 1 to {most} span lengths, not {n}",
                {"most": MAX_SPANS, "n": len(value)})
        return value

    @field_validator("span_m")
    @classmethod
    def _span_or_spans(cls, value: float | None, info: ValidationInfo) -> float | None:
        """``span_m`` alone, ``spans_m`` alone, or both for one equal span (simcore's rules).

        A one-entry ``spans_m`` fills an omitted ``span_m``: it is the same bridge.
        """
        if "spans_m" not in info.data:  # spans_m itself was invalid and is reported on its own
            return value
        spans = info.data["spans_m"]
        if spans is None:
            if value is None:
                raise PydanticCustomError(
                    "span_missing", "give span_m (one span) or spans_m (1 to {most} spans), "
                    "each in {range}", {"most": MAX_SPANS, "range": _R["span_m"].text()})
            return value
        if len(spans) > 1:
            if value is not None:
                raise PydanticCustomError(
                    "span_with_spans", "the length of a single span; with {n} spans in "
                    "spans_m give spans_m only (or span_m null)", {"n": len(spans)})
            return None
        if value is not None and value != spans[0]:
            raise PydanticCustomError(
                "span_disagrees", "{span} disagrees with spans_m = {spans}; give one of "
                "them", {"span": value, "spans": spans})
        return spans[0]

    @property
    def span_lengths_m(self) -> tuple[float, ...]:
        """Length of every span left to right, m (one entry for a simply supported girder)."""
        if self.spans_m is not None and len(self.spans_m) > 1:
            return tuple(self.spans_m)
        assert self.span_m is not None  # _span_or_spans
        return (self.span_m,)

    @field_validator("elastic_modulus_std_pa", "damping_ratio_std")
    @classmethod
    def _std_below_half_the_mean(cls, value: float | None, info: ValidationInfo) -> float | None:
        """Fill an omitted std from the paper's coefficient of variation; check the bound."""
        assert info.field_name is not None
        mean_name, cov = STATE_STD_OF[info.field_name]
        mean = info.data.get(mean_name)
        if mean is None:  # the mean itself was invalid and is reported on its own
            return value
        std = cov * mean if value is None else value
        message = state_std_error(info.field_name, std, mean)
        if message is not None:
            raise PydanticCustomError("std_out_of_range", message)
        return std

    model_config = with_examples(
        {
            "id": "girder-24m",
            "name": "24 m ballasted box girder",
            "span_m": 24.0,
            "elastic_modulus_pa": 3.45e10,
            "damping_ratio": 0.02,
            "elastic_modulus_std_pa": 2.76e9,
            "damping_ratio_std": 0.003,
            "area_m2": 8.7,
            "inertia_vertical_m4": 7.1,
            "deck_width_m": 12.6,
            "limits": {"deflection_ratio": 0.000625, "deck_acceleration_m_s2": 3.5},
        },
        {
            "id": "viaduct-2x23m",
            "name": "Continuous girder over two 23.1 m spans",
            "spans_m": [23.1, 23.1],
            "elastic_modulus_pa": 3.45e10,
            "damping_ratio": 0.02,
        },
    )


class BridgeUpdate(StrictModel):
    """Inspection update (admin): any of name, E, damping and their standard deviations,
    section properties, limits, bases.

    Omitted or null fields keep their value. A stored std kept while its mean changes must
    still lie below 0.5 * the new mean, else the update is 422 (send the std too).
    """

    name: str | None = Field(None, min_length=1, max_length=200)
    elastic_modulus_pa: ElasticModulusPa | None = Field(None, description="Pa.")
    damping_ratio: DampingRatio | None = Field(None, description="1.")
    elastic_modulus_std_pa: ElasticModulusStdPa | None = Field(
        None,
        description=_STD_DESC["elastic_modulus_std_pa"] + " In (0, 1e11] and below 0.5 * "
        "the resulting elastic_modulus_pa.",
    )
    damping_ratio_std: DampingRatioStd | None = Field(
        None,
        description=_STD_DESC["damping_ratio_std"] + " In (0, 0.05] and below 0.5 * the "
        "resulting damping_ratio.",
    )
    poisson_ratio: PoissonRatio | None = None
    area_m2: AreaM2 | None = None
    inertia_vertical_m4: InertiaVerticalM4 | None = None
    inertia_lateral_m4: InertiaLateralM4 | None = None
    torsion_constant_m4: TorsionConstantM4 | None = None
    density_kg_m3: DensityKgM3 | None = None
    extra_mass_kg_m: ExtraMassKgM | None = None
    track_eccentricity_m: TrackEccentricityM | None = None
    deck_width_m: DeckWidthM | None = None
    rail_height_above_shear_centre_m: RailHeightM | None = None
    limits: BridgeLimitsPatch | None = None
    limit_basis: LimitBasisPatch | None = None
    sensor_noise: SensorNoisePatch | None = None

    model_config = with_examples(
        {"elastic_modulus_pa": 3.3e10, "damping_ratio": 0.022},
        {"elastic_modulus_pa": 3.3e10, "elastic_modulus_std_pa": 1.5e9},
        {"sensor_noise": {"max_deck_acceleration_m_s2": {"absolute": 0.02, "relative": 0.03}}},
        {
            "limits": {"wheel_unloading_rate": 0.55},
            "limit_basis": {"wheel_unloading_rate": "operator rule R-12: dP/P <= 0.55"},
        },
    )


class LimitsOut(BaseModel):
    """Stored limits (not re-validated: a record is shown as stored)."""

    deflection_ratio: float
    deck_acceleration_m_s2: float
    derailment_coefficient: float
    wheel_unloading_rate: float
    carbody_vertical_acceleration_m_s2: float
    carbody_lateral_acceleration_m_s2: float


class SpanLimits(BaseModel):
    """The limits of one span that depend on its length."""

    span: int = Field(description="Span number, 1 = the left end span.")
    span_m: float = Field(description="Span length, m.")
    deflection_limit_m: float = Field(
        description="Allowed max mid-span displacement of this span, m (span_m x "
        "limits.deflection_ratio)."
    )


class BridgeOut(BaseModel):
    """A bridge as stored, with its derived deflection limits and the basis of every limit."""

    id: str
    name: str
    span_m: float | None = Field(
        description="Span of a simply supported girder, m; null for a continuous girder."
    )
    spans_m: list[float] = Field(
        description="Span lengths left to right, m: one entry (span_m) for a simply supported "
        "girder, 2 or 3 for a continuous one."
    )
    elastic_modulus_pa: float
    damping_ratio: float
    elastic_modulus_std_pa: float = Field(description=_STD_DESC["elastic_modulus_std_pa"])
    damping_ratio_std: float = Field(description=_STD_DESC["damping_ratio_std"])
    poisson_ratio: float
    area_m2: float
    inertia_vertical_m4: float
    inertia_lateral_m4: float
    torsion_constant_m4: float
    density_kg_m3: float
    extra_mass_kg_m: float
    track_eccentricity_m: float
    deck_width_m: float
    rail_height_above_shear_centre_m: float
    limits: LimitsOut
    limit_basis: dict[str, str] = Field(
        description="Per limit name: the code clause it comes from, the admin's text, or "
        "'set by admin on <date>'."
    )
    sensor_noise: dict[str, SensorNoise] = Field(
        description="Per output: absolute (output unit) and relative (1) standard deviations "
        "of one measurement."
    )
    active_model_version: str | None
    updated_at: StoredDatetime

    @computed_field  # type: ignore[prop-decorator]
    @property
    def deflection_limit_m(self) -> float:
        """Allowed max midspan displacement, m: span x deflection ratio; for a continuous
        girder the smallest span limit (the surrogate predicts the largest mid-span
        displacement over the spans, whichever span it is in)."""
        return min(self.spans_m) * self.limits.deflection_ratio

    @computed_field  # type: ignore[prop-decorator]
    @property
    def limits_per_span(self) -> list[SpanLimits]:
        """Per span, left to right: its length and its deflection limit, m."""
        ratio = self.limits.deflection_ratio
        return [SpanLimits(span=k, span_m=length, deflection_limit_m=length * ratio)
                for k, length in enumerate(self.spans_m, start=1)]


DEFAULT_BRIDGE = BridgeCreate(
    id=DEFAULT_BRIDGE_ID,
    name="Paper 23.1 m simply supported ballastless girder",
    span_m=23.1,
    elastic_modulus_pa=3.45e10,
    damping_ratio=0.02,
    elastic_modulus_std_pa=2.76e9,  # 0.08 * 3.45e10 (paper Table 3)
    damping_ratio_std=0.003,  # 0.15 * 0.02
)
