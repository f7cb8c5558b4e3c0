"""The service's bridge vocabulary equals simcore's ``BridgeConfig`` (app never imports simcore).

Names, defaults (the paper's bridge) and allowed ranges are copied into
``app.schemas.bridges``; this test is the only place that imports both sides.
"""

from __future__ import annotations

import annotated_types as at
import pytest
from pydantic.fields import FieldInfo

from app.schemas.bridges import (
    BRIDGE_RANGES,
    DEFAULT_BRIDGE,
    MAX_SPANS,
    SECTION_DEFAULTS,
    BridgeCreate,
    BridgeOut,
    BridgeUpdate,
)
from app.schemas.common import Range
from app.services.bridges import _new_row, simcore_bridge_config, to_out
from simcore import config as simcore_config
from simcore.config import BridgeConfig, PassageConfig

#: simcore bridge keys that are numerical choices, not properties of a bridge.
NOT_A_PROPERTY = {"n_elements"}
#: simcore bridge keys that are lists, not scalars with a range: the span lengths of a
#: continuous girder (each entry in the range of ``span_m``).
LISTS = {"spans_m"}
#: Keys fixed when a bridge is created (PATCH cannot change them).
FIXED = {"span_m", "spans_m"}


def _simcore_range(info: FieldInfo) -> Range:
    low = high = None
    low_open = high_open = False
    for item in info.metadata:
        if isinstance(item, at.Gt):
            low, low_open = item.gt, True
        elif isinstance(item, at.Ge):
            low = item.ge
        elif isinstance(item, at.Lt):
            high, high_open = item.lt, True
        elif isinstance(item, at.Le):
            high = item.le
    assert low is not None and high is not None, info
    return Range(float(low), float(high), low_open, high_open)  # type: ignore[arg-type]


def _app_range(model: type[BridgeCreate] | type[BridgeUpdate], name: str) -> Range:
    info = model.model_fields[name]
    found = [m for m in info.metadata if isinstance(m, Range)]
    if not found:  # optional fields: the Range sits inside ``X | None``
        found = [m for arg in getattr(info.annotation, "__args__", ())
                 for m in getattr(arg, "__metadata__", ()) if isinstance(m, Range)]
    assert len(found) == 1, (model.__name__, name)
    return found[0]


def test_bridge_names_equal_simcore() -> None:
    simcore_names = set(BridgeConfig.model_fields) - NOT_A_PROPERTY
    assert set(BRIDGE_RANGES) == simcore_names - LISTS
    assert set(SECTION_DEFAULTS) == simcore_names - LISTS - {"span_m", "elastic_modulus_pa",
                                                             "damping_ratio"}
    assert simcore_names <= set(BridgeOut.model_fields)
    assert simcore_names <= set(BridgeCreate.model_fields)
    assert simcore_names - FIXED <= set(BridgeUpdate.model_fields)
    assert not FIXED & set(BridgeUpdate.model_fields)


def test_span_list_bounds_equal_simcore() -> None:
    simcore = BridgeConfig.model_fields["spans_m"].metadata
    app = BridgeCreate.model_fields["spans_m"].metadata
    lengths = {type(m): m for m in simcore if isinstance(m, at.MinLen | at.MaxLen)}
    assert lengths == {type(m): m for m in app if isinstance(m, at.MinLen | at.MaxLen)}
    assert (lengths[at.MinLen].min_length, lengths[at.MaxLen].max_length) == (1, MAX_SPANS)
    assert MAX_SPANS == simcore_config.MAX_SPANS
    span = BRIDGE_RANGES["span_m"]
    assert (span.low, span.high, span.low_open) == (0.0, simcore_config.MAX_SPAN_M, True)
    entry = BridgeCreate.model_fields["spans_m"].annotation.__args__[0].__args__[0]
    assert [m for m in entry.__metadata__ if isinstance(m, Range)] == [span], (
        "each span in the range of span_m")


def test_bridge_bounds_equal_simcore() -> None:
    for name, app_range in BRIDGE_RANGES.items():
        assert app_range == _simcore_range(BridgeConfig.model_fields[name]), name
        assert _app_range(BridgeCreate, name) == app_range, name
        if name not in FIXED:
            assert _app_range(BridgeUpdate, name) == app_range, name


def test_bridge_defaults_equal_simcore() -> None:
    simcore = BridgeConfig()
    for name, value in SECTION_DEFAULTS.items():
        assert value == getattr(simcore, name), name
        assert BridgeCreate.model_fields[name].default == value, name
    for name in ("span_m", "elastic_modulus_pa", "damping_ratio"):
        assert getattr(DEFAULT_BRIDGE, name) == getattr(simcore, name), name


def test_simcore_bridge_config_is_a_valid_simcore_bridge() -> None:
    row = _new_row(DEFAULT_BRIDGE)
    config = simcore_bridge_config(to_out(row))
    assert BridgeConfig(**config) == BridgeConfig(), "the default bridge is the paper's"
    assert PassageConfig.model_validate({"bridge": config}).bridge == BridgeConfig()
    assert config == BridgeConfig().model_dump(exclude={"n_elements"}), "the same dump"


@pytest.mark.parametrize("spans", [[23.1], [20.0, 25.0], [18.5, 23.1, 18.5]])
def test_a_girder_the_service_registers_is_the_same_simcore_girder(spans: list[float]) -> None:
    fields = {"id": "g", "name": "g", "elastic_modulus_pa": 3.45e10, "damping_ratio": 0.02}
    registered = BridgeCreate.model_validate({**fields, "spans_m": spans})
    config = simcore_bridge_config(to_out(_new_row(registered)))
    simcore = BridgeConfig.model_validate({"spans_m": spans})
    assert BridgeConfig.model_validate(config) == simcore
    assert simcore.span_lengths_m == registered.span_lengths_m == tuple(spans)
    assert (simcore.span_m, simcore.spans_m) == (
        (spans[0], None) if len(spans) == 1 else (None, tuple(spans)))


def test_sensor_noise_defaults_equal_simcores_stream_noise() -> None:
    from app.schemas.bridges import DEFAULT_SENSOR_NOISE
    from simcore.stream import DEFAULT_SENSOR_NOISE as STREAM_NOISE

    for name, (absolute, relative) in STREAM_NOISE.items():
        assert DEFAULT_SENSOR_NOISE[name] == {"absolute": absolute, "relative": relative}
