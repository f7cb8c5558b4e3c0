"""The service's bridge vocabulary equals simcore's ``BridgeConfig`` (app never imports simcore).

Names, defaults (the paper's bridge) and allowed ranges are copied into
``app.schemas.bridges``; this test is the only place that imports both sides.
"""

from __future__ import annotations

import annotated_types as at
from pydantic.fields import FieldInfo

from app.schemas.bridges import (
    BRIDGE_RANGES,
    DEFAULT_BRIDGE,
    SECTION_DEFAULTS,
    BridgeCreate,
    BridgeOut,
    BridgeUpdate,
)
from app.schemas.common import Range
from app.services.bridges import _new_row, simcore_bridge_config, to_out
from simcore.config import BridgeConfig, PassageConfig

#: simcore bridge keys that are numerical choices, not properties of a bridge.
NOT_A_PROPERTY = {"n_elements"}
#: simcore bridge keys the service does not register yet: the span lengths of a continuous
#: girder (issue 13, item 2; simcore has them, the service part follows).
NOT_YET_IN_THE_SERVICE = {"spans_m"}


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
    simcore_names = set(BridgeConfig.model_fields) - NOT_A_PROPERTY - NOT_YET_IN_THE_SERVICE
    assert set(BRIDGE_RANGES) == simcore_names
    assert set(SECTION_DEFAULTS) == simcore_names - {"span_m", "elastic_modulus_pa",
                                                    "damping_ratio"}
    assert simcore_names <= set(BridgeOut.model_fields)
    assert simcore_names <= set(BridgeCreate.model_fields)
    assert simcore_names - {"span_m"} <= set(BridgeUpdate.model_fields)


def test_bridge_bounds_equal_simcore() -> None:
    for name, app_range in BRIDGE_RANGES.items():
        assert app_range == _simcore_range(BridgeConfig.model_fields[name]), name
        assert _app_range(BridgeCreate, name) == app_range, name
        if name != "span_m":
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


def test_sensor_noise_defaults_equal_simcores_stream_noise() -> None:
    from app.schemas.bridges import DEFAULT_SENSOR_NOISE
    from simcore.stream import DEFAULT_SENSOR_NOISE as STREAM_NOISE

    for name, (absolute, relative) in STREAM_NOISE.items():
        assert DEFAULT_SENSOR_NOISE[name] == {"absolute": absolute, "relative": relative}
