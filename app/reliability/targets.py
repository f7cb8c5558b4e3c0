"""EN 1990 target reliability indices per criterion (Annex C, Table C2, consequence class RC2).

| class | 1 year | 50 years |
|---|---|---|
| ULS | 4.7 | 3.8 |
| irreversible SLS | 2.9 | 1.5 |

Running safety (derailment coefficient, wheel unloading) and the deck acceleration (EN 1990
A2.4.4.2.1 lists it under traffic safety: ballast instability, loss of wheel-rail contact) are
taken as ULS; the deflection (deck deformation, track geometry) as SLS with the irreversible
targets. The car-body accelerations are passenger comfort (EN 1990 A2.4.4.3), a reversible
serviceability state for which EN 1990 sets no target: their period probability is reported
without a target (``None``) and they never govern a speed limit.

For a period of ``T`` years other than 1 and 50 the one-year target is carried over
independent years, :math:`\\Phi(\\beta_T) = \\Phi(\\beta_1)^T` (EN 1990 C.6 (C.3)).
"""

from __future__ import annotations

import math

from scipy import special

#: Limit-state class of every criterion the surrogate predicts.
CRITERION_CLASS: dict[str, str] = {
    "max_midspan_displacement_m": "SLS",
    "max_deck_acceleration_m_s2": "ULS",
    "max_wheel_unloading_rate": "ULS",
    "max_derailment_coefficient": "ULS",
    "max_carbody_vertical_acceleration_m_s2": "comfort",
    "max_carbody_lateral_acceleration_m_s2": "comfort",
}

#: Table C2 targets by class and reference period (years).
TABLE_C2: dict[str, dict[int, float]] = {"ULS": {1: 4.7, 50: 3.8}, "SLS": {1: 2.9, 50: 1.5}}


def target_reliability_index(criterion: str, years: float) -> tuple[float | None, str, str]:
    """``(beta_target, limit-state class, basis text)`` of ``criterion`` over ``years``.

    ``beta_target`` is ``None`` for the comfort criteria (no EN 1990 target).
    """
    cls = CRITERION_CLASS[criterion]
    if cls == "comfort":
        return None, cls, ("passenger comfort (EN 1990 A2.4.4.3), a reversible state: EN 1990 "
                           "sets no target reliability")
    name = "ULS" if cls == "ULS" else "irreversible SLS"
    table = TABLE_C2[cls]
    if years in table:
        beta = table[int(years)]
        return beta, cls, f"EN 1990 Table C2, RC2, {name}, {int(years)}-year reference period"
    one_year = table[1]
    p = -math.expm1(years * math.log(float(special.ndtr(one_year))))
    beta = float(-special.ndtri(p))
    return beta, cls, (f"EN 1990 Table C2, RC2, {name}: the 1-year target {one_year} over "
                       f"{years:g} independent years (C.3)")
