"""Bridge records: default bridge, cache, create, inspection updates (values and their
standard deviations), simcore bridge config, limits and the evaluation's view of a bridge."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from datetime import date
from typing import Any

from sqlalchemy.orm import Session

from app.audit import audit
from app.errors import Conflict, InvalidInput, NotFound
from app.evaluation import BridgeCriteria
from app.limits import LIMIT_NAMES, admin_basis, code_basis, limit_basis_for, resolve_bases
from app.monitoring import residuals
from app.orm import BridgeRow, utcnow
from app.repositories import bridges as repo
from app.revision import bump
from app.runtime import Runtime
from app.schemas.bridges import (
    BRIDGE_RANGES,
    DEFAULT_BRIDGE,
    DEFAULT_SENSOR_NOISE,
    SECTION_DEFAULTS,
    STATE_STD_OF,
    STATE_STD_RANGES,
    BridgeCreate,
    BridgeOut,
    BridgeUpdate,
    LimitsOut,
    SensorNoise,
    SensorNoisePatch,
    state_std_error,
)
from app.vocab import OUTPUT_NAMES

#: Properties an inspection update may change besides name, limits and bases.
_UPDATABLE = ("elastic_modulus_pa", "damping_ratio", *STATE_STD_RANGES, *SECTION_DEFAULTS)


#: Scalar properties stored under their own name (``span_m`` is stored as the length between
#: the end supports, see :class:`app.orm.BridgeRow`).
_STORED_AS_IS = tuple(name for name in BRIDGE_RANGES if name != "span_m")


def to_out(row: BridgeRow) -> BridgeOut:
    """Schema view of a stored bridge."""
    limits = LimitsOut.model_validate(row.limits)
    spans = row.spans_m  # null: a single span of row.span_m
    return BridgeOut(
        id=row.id,
        name=row.name,
        span_m=row.span_m if spans is None else None,
        spans_m=[row.span_m] if spans is None else list(spans),
        **{name: getattr(row, name) for name in _STORED_AS_IS},
        **{name: getattr(row, name) for name in STATE_STD_RANGES},
        limits=limits,
        limit_basis=resolve_bases(limits.model_dump(), row.limit_basis or {}),
        sensor_noise={name: SensorNoise.model_validate(value)
                      for name, value in sensor_noise(row.sensor_noise).items()},
        active_model_version=row.active_model_version,
        updated_at=row.updated_at,
    )


def sensor_noise(
    stored: Mapping[str, Mapping[str, float]] | None, patch: SensorNoisePatch | None = None
) -> dict[str, dict[str, float]]:
    """Sensor noise of every output: the defaults, then ``stored``, then ``patch``."""
    out = {name: dict(value) for name, value in DEFAULT_SENSOR_NOISE.items()}
    out.update({name: dict(value) for name, value in (stored or {}).items()})
    if patch is not None:
        out.update(patch.model_dump(exclude_none=True))
    return out


def limit_for(output: str, bridge: BridgeOut) -> float | None:
    """Code limit of ``output`` on ``bridge`` in the output's unit; ``None`` if none applies.

    The displacement's limit is ``bridge.deflection_limit_m``: span x deflection ratio, on a
    continuous girder the shortest span's (the surrogate predicts the largest mid-span
    displacement over the spans, not which span it is in).
    """
    lim = bridge.limits
    return {
        "max_midspan_displacement_m": bridge.deflection_limit_m,
        "max_deck_acceleration_m_s2": lim.deck_acceleration_m_s2,
        "max_wheel_unloading_rate": lim.wheel_unloading_rate,
        "max_derailment_coefficient": lim.derailment_coefficient,
        "max_carbody_vertical_acceleration_m_s2": lim.carbody_vertical_acceleration_m_s2,
        "max_carbody_lateral_acceleration_m_s2": lim.carbody_lateral_acceleration_m_s2,
    }.get(output)


def noise_of(bridge: BridgeOut) -> dict[str, residuals.SensorNoise]:
    """The sensor noise of every output of ``bridge`` as plain values."""
    return {name: residuals.SensorNoise(noise.absolute, noise.relative)
            for name, noise in bridge.sensor_noise.items()}


def criteria_of(bridge: BridgeOut) -> BridgeCriteria:
    """What evaluating a passage needs of ``bridge``, as plain values."""
    return BridgeCriteria(
        elastic_modulus_pa=bridge.elastic_modulus_pa,
        damping_ratio=bridge.damping_ratio,
        limits={name: limit_for(name, bridge) for name in OUTPUT_NAMES},
        limit_bases={name: limit_basis_for(name, bridge) for name in OUTPUT_NAMES},
        sensor_noise=noise_of(bridge),
    )


def simcore_bridge_config(bridge: BridgeOut) -> dict[str, float | list[float]]:
    """The ``bridge`` section of a simcore passage config for ``bridge``.

    Every ``simcore.config.BridgeConfig`` property the service stores (span, E, damping and
    the cross-section and mass properties, SI units); ``n_elements`` is a discretisation
    choice and is left to simcore's default. The standard deviations of E and damping are not
    simcore properties and are left out. A simply supported girder has ``span_m`` (the section
    is as before continuous girders existed); a continuous one ``spans_m`` instead.
    """
    span: dict[str, float | list[float]] = (
        {"span_m": float(bridge.span_m)} if bridge.span_m is not None
        else {"spans_m": [float(length) for length in bridge.spans_m]})
    return {**span, **{name: float(getattr(bridge, name)) for name in _STORED_AS_IS}}


def refresh_cache(session: Session, rt: Runtime) -> None:
    """Reload every bridge into ``rt.bridges``."""
    rt.bridges = {row.id: to_out(row) for row in repo.all_rows(session)}


def ensure_default(session: Session) -> None:
    """Insert the paper's 23.1 m bridge if it is missing."""
    if repo.get(session, DEFAULT_BRIDGE.id) is None:
        repo.add(session, _new_row(DEFAULT_BRIDGE))
        bump(session)
        session.commit()


def _record_bases(
    recorded: Mapping[str, str],
    limits: Mapping[str, float],
    changed: Iterable[str],
    given: Mapping[str, str],
    on: date,
) -> dict[str, str]:
    """Bases to store after limits ``changed`` were set and texts ``given`` sent.

    A changed limit at a code value drops its recorded text (the code's basis applies);
    at any other value it records ``set by admin on <on>``; a text the admin sent wins.
    """
    out = dict(recorded)
    for name in changed:
        if code_basis(name, limits[name]) is None:
            out[name] = admin_basis(on)
        else:
            out.pop(name, None)
    out.update(given)
    return out


def _new_row(data: BridgeCreate) -> BridgeRow:
    now = utcnow()
    limits = data.limits.model_dump()
    given = data.limit_basis.model_dump(exclude_none=True) if data.limit_basis else {}
    spans = data.span_lengths_m
    return BridgeRow(
        id=data.id,
        name=data.name,
        span_m=sum(spans),
        spans_m=list(spans) if len(spans) > 1 else None,
        **{name: getattr(data, name) for name in _STORED_AS_IS},
        **{name: getattr(data, name) for name in STATE_STD_RANGES},
        limits=limits,
        limit_basis=_record_bases({}, limits, LIMIT_NAMES, given, now.date()),
        sensor_noise=sensor_noise(None, data.sensor_noise),
        created_at=now,
        updated_at=now,
    )


def create(session: Session, rt: Runtime, data: BridgeCreate) -> BridgeOut:
    """Store a new bridge.

    Raises
    ------
    Conflict
        The id is taken.
    """
    if repo.get(session, data.id) is not None:
        raise Conflict(f"bridge {data.id!r} already exists")
    row = _new_row(data)
    repo.add(session, row)
    bump(session)
    with rt.cache_lock:
        session.commit()
        out = to_out(row)
        rt.bridges[out.id] = out
    audit("bridge.created", bridge_id=out.id, fields=data.model_dump(mode="json"))
    return out


def _check_stds(row: BridgeRow, values: Mapping[str, Any]) -> None:
    """Every std or mean that ``values`` changes leaves a valid std (below 0.5 * its mean).

    A pair the update does not touch is not checked (a stored record is kept as stored).

    Raises
    ------
    InvalidInput
        A std sent in ``values`` is too large for its mean, or a stored std kept while its
        mean changes would be (the detail asks to send the std too).
    """
    for name, (mean_name, _cov) in STATE_STD_OF.items():
        if name not in values and mean_name not in values:
            continue
        std = values.get(name, getattr(row, name))
        mean = values.get(mean_name, getattr(row, mean_name))
        message = state_std_error(name, std, mean)
        if message is None:
            continue
        if name in values:
            raise InvalidInput(f"{name}: {message}")
        raise InvalidInput(
            f"{name}: the stored value {std:.6g} is not valid for the new {mean_name} "
            f"({message}); send {name} too"
        )


def update(session: Session, rt: Runtime, bridge_id: str, data: BridgeUpdate) -> BridgeOut:
    """Apply an inspection update (name, E, damping and their standard deviations, section
    properties, limits, bases, sensor noise).

    A std the update does not send keeps its stored value, also when its mean changes.

    Raises
    ------
    NotFound
        Unknown bridge id.
    InvalidInput
        A resulting std is not below 0.5 * its resulting mean (nothing is changed).
    """
    row = repo.get(session, bridge_id)
    if row is None:
        raise NotFound(f"bridge {bridge_id!r} not found")
    values: dict[str, Any] = data.model_dump(include=set(_UPDATABLE), exclude_none=True)
    _check_stds(row, values)
    now = utcnow()
    if data.name is not None:
        row.name = data.name
    for name, value in values.items():
        setattr(row, name, value)
    patch = data.limits.model_dump(exclude_none=True) if data.limits else {}
    given = data.limit_basis.model_dump(exclude_none=True) if data.limit_basis else {}
    if patch or given:
        limits = {**row.limits, **patch}
        row.limits = limits
        row.limit_basis = _record_bases(row.limit_basis or {}, limits, patch, given, now.date())
    if data.sensor_noise is not None:
        row.sensor_noise = sensor_noise(row.sensor_noise, data.sensor_noise)
    row.updated_at = now
    bump(session)
    with rt.cache_lock:
        session.commit()
        out = to_out(row)
        rt.bridges[out.id] = out
    audit("bridge.updated", bridge_id=bridge_id, changes=data.model_dump(mode="json",
                                                                         exclude_none=True))
    return out
