"""Passage configuration: the public JSON contract, every key listed in docs/config.md.

Every model is a frozen pydantic model in SI units with the unit in the key name. Every omitted
key defaults to the paper's case (Tables 1 and 2, 8 cars at 300 km/h, German low interference).
Unknown keys and out-of-range values are rejected; :func:`format_validation_error` turns the
pydantic error into one line that names the key and the allowed range. A config source is a
file, inline JSON (a string starting with ``{``) or ``-`` for standard input.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any, Literal, Self

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)

from simcore.vocabulary import IrregularitySpectrum, SolverMethod, TrainModel

PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


#: Number of spans a continuous girder may have.
MAX_SPANS = 3
#: Largest length of one span [m] (the bound of ``span_m`` and of every ``spans_m`` entry).
MAX_SPAN_M = 200.0


class BridgeConfig(_Frozen):
    """Box girder over one span (paper Table 2) or continuous over 2 or 3 spans.

    ``span_m`` is the length of a simply supported girder; ``spans_m`` the span lengths of a
    continuous one, left to right (fork supports at both ends and over every interior pier).
    A one-entry ``spans_m`` is the same bridge as ``span_m`` and is stored as ``span_m``
    (``spans_m`` null), so a single-span config dumps exactly as before; with 2 or 3 spans
    ``span_m`` is null. ``n_elements`` counts the beam elements of every span.
    """

    #: Length of a single span; null when ``spans_m`` describes a continuous girder.
    span_m: float | None = Field(23.1, gt=0, le=MAX_SPAN_M)
    #: Span lengths of a continuous girder (2 or 3 entries, each > 0 and <= 200 m); left out of
    #: the dump when null, so a single span dumps (and hashes) as before.
    spans_m: tuple[float, ...] | None = Field(None, min_length=1, max_length=MAX_SPANS,
                                              exclude_if=lambda value: value is None)
    elastic_modulus_pa: float = Field(3.45e10, gt=1e9, le=1e12)
    poisson_ratio: float = Field(0.2, ge=0, lt=0.5)
    area_m2: float = Field(8.494, gt=0, le=100)
    inertia_vertical_m4: float = Field(6.78, gt=0, le=1e4)
    inertia_lateral_m4: float = Field(80.296, gt=0, le=1e4)
    #: St-Venant torsion constant of the closed box (Bredt), see docs/physics.md.
    torsion_constant_m4: float = Field(11.5, gt=0, le=1e4)
    density_kg_m3: float = Field(2500.0, gt=0, le=1e5)
    #: Secondary dead load (track, ballastless slab, barriers), spread over the deck width.
    extra_mass_kg_m: float = Field(16000.0, ge=0, le=1e6)
    damping_ratio: float = Field(0.02, ge=0, lt=0.2)
    n_elements: int = Field(20, ge=2, le=400)
    #: Lateral offset of the loaded track's centre line from the girder axis.
    track_eccentricity_m: float = Field(2.5, ge=-20, le=20)
    #: Deck width over which the secondary dead load's polar mass is spread (paper Table 2).
    deck_width_m: float = Field(13.1, gt=0, le=100)
    #: Height of the rail head above the girder's shear centre (lever arm of lateral wheel forces).
    rail_height_above_shear_centre_m: float = Field(1.3, ge=0, le=20)

    @model_validator(mode="before")
    @classmethod
    def _one_span_form(cls, data: Any) -> Any:
        """Store one span as ``span_m``; with 2 or 3 ``spans_m`` an omitted ``span_m`` is null.

        Raises
        ------
        ValueError
            If ``span_m`` is given with 2 or 3 spans, or disagrees with a one-entry
            ``spans_m`` (the entries themselves are checked by :meth:`_span_lengths`).
        """
        if not isinstance(data, dict) or data.get("spans_m") is None:
            return data
        spans = data["spans_m"]
        if not isinstance(spans, list | tuple) or len(spans) != 1:
            if isinstance(spans, list | tuple) and len(spans) > 1:
                if data.get("span_m") is not None:
                    raise ValueError(
                        f"span_m is the length of a single span; with {len(spans)} spans in "
                        "spans_m give spans_m only (or span_m null)")
                return {**data, "span_m": None}
            return data  # not a list, or empty: the field validation reports it
        given = data.get("span_m")
        if given is not None and given != spans[0]:
            raise ValueError(f"span_m = {given!r} and spans_m = {list(spans)!r} disagree; "
                             "give one of them")
        return {**data, "span_m": spans[0], "spans_m": None}

    @field_validator("spans_m")
    @classmethod
    def _span_lengths(cls, value: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if value is not None and any(not (0.0 < v <= MAX_SPAN_M) for v in value):
            raise ValueError(f"each span length must be > 0 and <= {MAX_SPAN_M:g} m")
        return value

    @model_validator(mode="after")
    def _some_span(self) -> BridgeConfig:
        if self.span_m is None and self.spans_m is None:
            raise ValueError("give span_m (one span) or spans_m (2 or 3 spans)")
        return self

    @property
    def span_lengths_m(self) -> tuple[float, ...]:
        """Length of every span, left to right [m] (one entry for a simply supported girder)."""
        if self.spans_m is not None:
            return self.spans_m
        assert self.span_m is not None  # _some_span
        return (self.span_m,)

    @property
    def total_length_m(self) -> float:
        """Length of the girder between its end supports, the sum of the spans [m]."""
        return float(sum(self.span_lengths_m))

    @property
    def mass_per_length_kg_m(self) -> float:
        """Translational mass per unit length, density * area + extra mass [kg/m]."""
        return self.density_kg_m3 * self.area_m2 + self.extra_mass_kg_m


class TrainBase(_Frozen):
    """Train of identical four-axle cars (paper Table 1): the keys every train model reads
    (car geometry, masses and suspension; the load models take their axles from it).

    ``train`` is one of :class:`Car31Train`, :class:`SprungMassTrain` and
    :class:`MovingForceTrain`, chosen by ``model`` (``car31`` when omitted): the keys of one
    model are rejected in another's config.
    """

    model: TrainModel = "car31"
    n_cars: int = Field(8, ge=1, le=20)
    #: One car-body mass for every car, or one per car (passenger load varies per car).
    carbody_mass_kg: float | tuple[float, ...] = 40000.0
    #: Table 1 lists J_cx = 1.84e6 and J_cy = 5.06e5; read here as pitch and roll (the pitch
    #: and yaw inertias of a slender 25 m car are both about m L^2 / 12), see docs/physics.md.
    carbody_roll_inertia_kg_m2: PositiveFloat = 5.06e5
    carbody_pitch_inertia_kg_m2: PositiveFloat = 1.84e6
    carbody_yaw_inertia_kg_m2: PositiveFloat = 1.92e6
    bogie_mass_kg: PositiveFloat = 3200.0
    bogie_roll_inertia_kg_m2: PositiveFloat = 3200.0
    bogie_pitch_inertia_kg_m2: PositiveFloat = 6800.0
    bogie_yaw_inertia_kg_m2: PositiveFloat = 7300.0
    wheelset_mass_kg: PositiveFloat = 2400.0
    wheelset_roll_inertia_kg_m2: PositiveFloat = 1210.0
    wheelset_yaw_inertia_kg_m2: PositiveFloat = 1210.0
    primary_vertical_stiffness_n_m: PositiveFloat = 1.04e6
    primary_lateral_stiffness_n_m: PositiveFloat = 3.0e6
    #: Not in the paper (Table 1): typical CRH value, see docs/physics.md.
    primary_longitudinal_stiffness_n_m: PositiveFloat = 1.0e7
    secondary_vertical_stiffness_n_m: PositiveFloat = 2.4e5
    secondary_lateral_stiffness_n_m: PositiveFloat = 4.0e5
    primary_vertical_damping_n_s_m: float = Field(5.0e4, ge=0)
    primary_lateral_damping_n_s_m: float = Field(0.0, ge=0)
    secondary_vertical_damping_n_s_m: float = Field(6.0e4, ge=0)
    secondary_lateral_damping_n_s_m: float = Field(3.0e4, ge=0)
    half_wheelbase_m: PositiveFloat = 1.25  #: d1
    half_bogie_distance_m: PositiveFloat = 8.68  #: d2
    half_car_length_m: PositiveFloat = 12.5  #: d3, half the distance between couplers
    half_primary_span_m: PositiveFloat = 0.748  #: d4
    half_secondary_span_m: PositiveFloat = 0.978  #: d5
    wheel_radius_m: PositiveFloat = 0.43
    bogie_to_wheelset_height_m: PositiveFloat = 0.28  #: d6
    secondary_to_bogie_height_m: PositiveFloat = 0.14  #: d7
    carbody_to_secondary_height_m: PositiveFloat = 1.7  #: d8
    #: Lateral distance between the two wheel-rail contact points (2 b0).
    track_gauge_m: PositiveFloat = 1.5
    #: Linear Kalker creep coefficients at the reference wheel load (Kalker / Shen-Hedrick-Elkins).
    creep_longitudinal_n: PositiveFloat = 1.1e7  #: f11
    creep_lateral_n: PositiveFloat = 1.0e7  #: f22
    creep_lateral_spin_n_m: float = Field(2.3e4, ge=0)  #: f23
    creep_spin_n_m2: float = Field(85.0, ge=0)  #: f33
    creep_reference_wheel_load_n: PositiveFloat = 68.7e3
    #: Distance the train runs on rigid, irregular track before the first axle reaches the bridge.
    approach_length_m: float = Field(100.0, ge=0, le=2000)
    @field_validator("carbody_mass_kg")
    @classmethod
    def _positive_masses(cls, value: float | tuple[float, ...]) -> float | tuple[float, ...]:
        values = value if isinstance(value, tuple) else (value,)
        if not values or any(not (1000.0 <= v <= 2.0e5) for v in values):
            raise ValueError("each car-body mass must be in [1000, 200000] kg")
        return value

    @model_validator(mode="after")
    def _one_mass_per_car(self) -> Self:
        if isinstance(self.carbody_mass_kg, tuple) and len(self.carbody_mass_kg) != self.n_cars:
            raise ValueError(
                f"carbody_mass_kg has {len(self.carbody_mass_kg)} values, n_cars is {self.n_cars}"
            )
        return self

    def carbody_masses_kg(self) -> tuple[float, ...]:
        """Car-body mass of every car [kg]."""
        if isinstance(self.carbody_mass_kg, tuple):
            return self.carbody_mass_kg
        return (float(self.carbody_mass_kg),) * self.n_cars


class Car31Train(TrainBase):
    """31-DOF cars with wheel-rail contact (the paper's vehicle model)."""

    model: Literal["car31"] = "car31"


class SprungMassTrain(TrainBase):
    """One mass on a spring and dashpot with a massless contact point (the VBI benchmark)."""

    model: Literal["sprung_mass"] = "sprung_mass"
    mass_kg: PositiveFloat = 5750.0
    stiffness_n_m: PositiveFloat = 1.595e6
    damping_n_s_m: float = Field(0.0, ge=0)


class MovingForceTrain(TrainBase):
    """Constant axle loads: the car geometry's, or explicit axles that override it."""

    model: Literal["moving_force"] = "moving_force"
    axle_positions_m: tuple[float, ...] | None = None
    axle_loads_n: tuple[float, ...] | None = None

    @model_validator(mode="after")
    def _explicit_axles(self) -> MovingForceTrain:
        if (self.axle_positions_m is None) != (self.axle_loads_n is None):
            raise ValueError("axle_positions_m and axle_loads_n must be given together")
        if self.axle_positions_m is not None and self.axle_loads_n is not None:
            if len(self.axle_positions_m) != len(self.axle_loads_n) or not self.axle_loads_n:
                raise ValueError("axle_positions_m and axle_loads_n must have the same length >= 1")
            if any(p < 0 for p in self.axle_positions_m):
                raise ValueError("axle_positions_m are distances behind the first axle, >= 0")
        return self


#: The config class of each ``train.model``.
TRAIN_MODELS: dict[str, type[TrainBase]] = {
    "car31": Car31Train, "sprung_mass": SprungMassTrain, "moving_force": MovingForceTrain}


def _train_model(value: Any) -> str | None:
    """The ``model`` of a train config or its input (``car31`` when omitted)."""
    if isinstance(value, dict):
        return value.get("model", "car31")
    return getattr(value, "model", None)


#: ``train``: a union of the train models, discriminated by ``model``.
TrainConfig = Annotated[
    Annotated[Car31Train, Tag("car31")]
    | Annotated[SprungMassTrain, Tag("sprung_mass")]
    | Annotated[MovingForceTrain, Tag("moving_force")],
    Discriminator(_train_model, custom_error_type="train_model",
                  custom_error_message=f"must be one of {', '.join(map(repr, TRAIN_MODELS))}"),
]


class IrregularityConfig(_Frozen):
    """Random track irregularity sample (German spectra, one-sided PSD)."""

    spectrum: IrregularitySpectrum = "german_low"
    seed: int = Field(0, ge=0)
    min_wavelength_m: float = Field(1.0, gt=0.05, le=1000)
    max_wavelength_m: float = Field(80.0, gt=0.1, le=5000)

    @model_validator(mode="after")
    def _band(self) -> IrregularityConfig:
        if self.min_wavelength_m >= self.max_wavelength_m:
            raise ValueError("min_wavelength_m must be smaller than max_wavelength_m")
        return self


class SolverConfig(_Frozen):
    """Time integration and coupling iteration."""

    method: SolverMethod = "iterative"
    #: Time step; default from the convergence study in docs/benchmarks.md.
    dt_s: float = Field(5.0e-4, gt=1e-6, le=0.01)
    tolerance: float = Field(0.01, gt=0, lt=1)
    max_iterations: int = Field(20, ge=1, le=200)
    #: Bridge modes kept (lowest first); null solves the full FE system.
    n_modes: int | None = Field(12, ge=1, le=2000)
    #: Newmark parameters (average acceleration by default).
    newmark_beta: float = Field(0.25, gt=0, le=0.5)
    newmark_gamma: float = Field(0.5, ge=0.5, le=1.0)
    #: Low-pass cut-off of the wheel-rail forces before dP/P and Q/P are evaluated
    #: (EN 14363 / UIC 518: 20 Hz); null evaluates the raw forces.
    wheel_force_cutoff_hz: float | None = Field(20.0, gt=0, le=500)


class PassageConfig(_Frozen):
    """One train passage over one bridge."""

    bridge: BridgeConfig = BridgeConfig()
    train: TrainConfig = Car31Train()
    speed_kmh: float = Field(300.0, gt=0, le=600)
    irregularity: IrregularityConfig = IrregularityConfig()
    solver: SolverConfig = SolverConfig()

    @property
    def speed_m_s(self) -> float:
        """Train speed [m/s]."""
        return self.speed_kmh / 3.6


#: The annotation of ``PassageConfig.train`` (the union of the train models).
_TRAIN_UNION = PassageConfig.model_fields["train"].annotation
_BOUND_WORDS = (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))


def _walk(loc: tuple[int | str, ...]) -> tuple[tuple[int | str, ...], Any]:
    """A :class:`PassageConfig` key path without the member tags pydantic puts in error
    locations (``train.car31.n_cars``, ``carbody_mass_kg.float``), and the pydantic
    ``FieldInfo`` of the key (``None`` for an unknown key)."""
    model: Any = PassageConfig
    key: list[int | str] = []
    info = None
    for part in loc:
        if model is _TRAIN_UNION and isinstance(part, str):
            if part in TRAIN_MODELS:
                model = TRAIN_MODELS[part]  # the train model's tag
                continue
            # a key path without the tag: the shared keys are the same in every model
            model = next((m for m in TRAIN_MODELS.values() if part in m.model_fields),
                         TrainBase)
        fields = getattr(model, "model_fields", None)
        if isinstance(part, int):
            key.append(part)  # a list index: the field's own bounds apply to each entry
            continue
        if fields is None:
            break  # the member type of a union field
        key.append(part)
        if part not in fields:
            return tuple(key), None  # an unknown key of a config section
        info = fields[part]
        model = info.annotation
    return tuple(key), info


def _field_at(loc: tuple[int | str, ...]) -> Any:
    """The pydantic ``FieldInfo`` of a :class:`PassageConfig` key path, or ``None``."""
    return _walk(loc)[1]


def allowed_range(loc: tuple[int | str, ...]) -> str | None:
    """The numeric bounds of a config key as text, e.g. ``">= 0 and < 0.2"``, or ``None``."""
    info = _field_at(loc)
    if info is None:
        return None
    bounds = []
    for meta in info.metadata:
        for attr, word in _BOUND_WORDS:
            value = getattr(meta, attr, None)
            if value is not None:
                bounds.append(f"{word} {value:g}" if isinstance(value, float) else
                              f"{word} {value}")
    return " and ".join(bounds) or None


def _key_of(loc: tuple[int | str, ...]) -> tuple[int | str, ...]:
    """``loc`` without the union-member tags pydantic appends (``carbody_mass_kg.float``)."""
    return _walk(loc)[0]


def format_validation_error(error: ValidationError) -> str:
    """One line naming each bad key, its value and what is allowed.

    E.g. ``bridge.damping_ratio = 0.3: must be >= 0 and < 0.2``.
    """
    problems: dict[str, list[str]] = {}
    for item in error.errors():
        raw = tuple(item["loc"])
        loc = _key_of(raw)
        value = item.get("input")
        reason = item["msg"].removeprefix("Value error, ")
        if item["type"] == "train_model" and isinstance(value, dict):
            loc, value = (*loc, "model"), value.get("model")
        tag = next((p for p in raw[1:2] if raw[:1] == ("train",) and p in TRAIN_MODELS), None)
        if item["type"] == "extra_forbidden" and tag is not None:
            owners = [m for m, c in TRAIN_MODELS.items() if loc[-1] in c.model_fields]
            reason = f"not a key of train.model = {tag!r}" + (
                f" (a key of {' and '.join(map(repr, owners))})" if owners else "")
        shown = "" if isinstance(value, dict) else f" = {value!r}"
        bounds = None if item["type"] == "extra_forbidden" else allowed_range(loc)
        if bounds and item["type"] in ("greater_than", "greater_than_equal", "less_than",
                                       "less_than_equal"):
            msg = f"must be {bounds}"
        elif bounds:
            msg = f"{reason} (allowed: {bounds})"
        else:
            msg = reason
        head = (".".join(str(p) for p in loc) or "config") + shown
        problems.setdefault(head, []).append(msg)
    return "invalid config: " + "; ".join(
        f"{head}: {' or '.join(msgs)}" for head, msgs in problems.items())


#: ``CONFIG`` argument that reads the config from standard input.
STDIN = "-"


def read_config_json(source: str | Path) -> dict[str, Any]:
    """The JSON object of a config ``source``: a file path, inline JSON or ``-`` (stdin).

    A string starting with ``{`` is the config itself, e.g. ``'{"speed_kmh": 350}'``.

    Raises
    ------
    ConfigError
        If the source cannot be read, is not JSON, or is not a JSON object.
    """
    text_source = str(source)
    if text_source == STDIN:
        name, text = "on stdin", sys.stdin.read()
    elif text_source.lstrip().startswith("{"):
        name, text = "(inline JSON)", text_source
    else:
        name = text_source
        try:
            text = Path(source).read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"cannot read config {source}: {exc.strerror}") from exc
    try:
        data: Any = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"config {name} is not valid JSON: {exc.msg} at line {exc.lineno} "
                          f"column {exc.colno}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"config {name} must be a JSON object")
    return data


def validate_config(data: dict[str, Any]) -> PassageConfig:
    """The full passage config of a (possibly partial) JSON object; omitted keys default.

    Raises
    ------
    ConfigError
        If a key is unknown or a value outside its allowed range (the message names both).
    """
    try:
        return PassageConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc)) from exc


def load_config(source: str | Path) -> PassageConfig:
    """Read and validate a passage config from a file, inline JSON or ``-`` (stdin).

    Raises
    ------
    ConfigError
        If the source cannot be read, is not a JSON object, or does not validate.
    """
    return validate_config(read_config_json(source))


class ConfigError(ValueError):
    """A passage config that cannot be used; the message names the key and the allowed range."""
