"""Code limits of a bridge: names, defaults, sane bounds and the basis of every limit.

One vocabulary for the service side (DESIGN.md section 8): the six limit names, the value the
paper's bridge uses, the physically sane range a limit may be set to (POST/PATCH refuse
anything else with 422) and the text that says where a limit comes from. A limit at a code
value gets that code's text; a limit set by an admin to any other value gets the
``limit_basis`` text the admin sent with it, else ``"set by admin on <YYYY-MM-DD>"``.

This module imports no schema, so the bridge schemas can import it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from datetime import date
from typing import TYPE_CHECKING, Literal, get_args

if TYPE_CHECKING:
    from app.schemas.bridges import BridgeOut

LimitName = Literal[
    "deflection_ratio",
    "deck_acceleration_m_s2",
    "derailment_coefficient",
    "wheel_unloading_rate",
    "carbody_vertical_acceleration_m_s2",
    "carbody_lateral_acceleration_m_s2",
]
LIMIT_NAMES: tuple[str, ...] = get_args(LimitName)

#: Default limits (the paper's ballastless 23.1 m bridge, TB 10621 / EN 1990 A2).
DEFAULT_LIMITS: dict[str, float] = {
    "deflection_ratio": 1 / 1600,
    "deck_acceleration_m_s2": 5.0,
    "derailment_coefficient": 0.8,
    "wheel_unloading_rate": 0.6,
    "carbody_vertical_acceleration_m_s2": 1.3,
    "carbody_lateral_acceleration_m_s2": 1.0,
}

#: Closed range ``[low, high]`` a limit may be set to (a 1e-320 limit made utilisations
#: infinite; anything outside these ranges is not a physical code limit).
LIMIT_BOUNDS: dict[str, tuple[float, float]] = {
    "deflection_ratio": (1e-4, 1e-2),  # L/10000 .. L/100
    "deck_acceleration_m_s2": (0.5, 20.0),
    "derailment_coefficient": (0.1, 2.0),
    "wheel_unloading_rate": (0.1, 1.0),
    "carbody_vertical_acceleration_m_s2": (0.1, 10.0),
    "carbody_lateral_acceleration_m_s2": (0.1, 10.0),
}

#: Code values with their basis, per limit; the first entry is the default.
CODE_BASES: dict[str, dict[float, str]] = {
    "deflection_ratio": {1 / 1600: "TB 10621 / paper: L/1600"},
    "deck_acceleration_m_s2": {
        5.0: "EN 1990 A2 A2.4.4.2.1: 5 m/s² ballastless deck",
        3.5: "EN 1990 A2 A2.4.4.2.1: 3.5 m/s² ballasted deck",
    },
    "derailment_coefficient": {0.8: "Q/P <= 0.8 (TB 10621 / UIC 518)"},
    "wheel_unloading_rate": {0.6: "dP/P <= 0.6 (TB 10621)"},
    "carbody_vertical_acceleration_m_s2": {
        1.3: "1.3 m/s² vertical (EN 1990 A2 A2.4.4.3 comfort / TB 10621)"
    },
    "carbody_lateral_acceleration_m_s2": {
        1.0: "1.0 m/s² lateral (EN 1990 A2 A2.4.4.3 comfort / TB 10621)"
    },
}

#: Basis of a non-code value stored before bases were recorded (migration 0002).
UNRECORDED_BASIS = "set by admin (date not recorded)"

#: The limit that applies to each surrogate output (app.vocab.OutputName).
OUTPUT_LIMITS: dict[str, str] = {
    "max_midspan_displacement_m": "deflection_ratio",
    "max_deck_acceleration_m_s2": "deck_acceleration_m_s2",
    "max_wheel_unloading_rate": "wheel_unloading_rate",
    "max_derailment_coefficient": "derailment_coefficient",
    "max_carbody_vertical_acceleration_m_s2": "carbody_vertical_acceleration_m_s2",
    "max_carbody_lateral_acceleration_m_s2": "carbody_lateral_acceleration_m_s2",
}


#: Limits given as a ratio of the span length (a continuous girder has one value per span,
#: ``BridgeOut.limits_per_span``); every other limit is the same on every span.
SPAN_LIMITS: tuple[str, ...] = ("deflection_ratio",)


def code_basis(name: str, value: float) -> str | None:
    """Basis text if ``value`` is a code value of limit ``name``, else ``None``."""
    for code_value, text in CODE_BASES.get(name, {}).items():
        if math.isclose(value, code_value, rel_tol=1e-9):
            return text
    return None


def admin_basis(on: date) -> str:
    """Basis of a limit an admin set to a non-code value without giving a text."""
    return f"set by admin on {on.isoformat()}"


def resolve_bases(limits: Mapping[str, float], recorded: Mapping[str, str]) -> dict[str, str]:
    """Basis of every limit: the recorded text, else the code text, else unrecorded.

    Parameters
    ----------
    limits
        Limit values by name.
    recorded
        Bases stored with the bridge (texts sent by admins, ``set by admin on ...``).
    """
    out = {}
    for name in LIMIT_NAMES:
        text = recorded.get(name) or code_basis(name, limits[name])
        out[name] = text or UNRECORDED_BASIS
    return out


def limit_basis_for(output_name: str, bridge: BridgeOut) -> str | None:
    """Basis of the limit that applies to surrogate output ``output_name`` on ``bridge``.

    ``None`` for an output the service knows no limit for. On a continuous girder the
    displacement's basis adds that the limit is the shortest span's (see
    ``BridgeOut.deflection_limit_m``).
    """
    name = OUTPUT_LIMITS.get(output_name)
    if name is None:
        return None
    basis = bridge.limit_basis.get(name)
    if name in SPAN_LIMITS and basis is not None and len(bridge.spans_m) > 1:
        spans = " + ".join(f"{length:g}" for length in bridge.spans_m)
        basis += (f"; continuous girder of spans {spans} m: the shortest span's limit "
                  f"(L = {min(bridge.spans_m):g} m) against the largest mid-span displacement")
    return basis
