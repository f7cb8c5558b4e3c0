"""Two-sided CUSUM drift test on standardised residuals (Page 1954; Montgomery, *Statistical
Quality Control*, ch. 9).

Per bridge and output, with :math:`\\tilde z = \\mathrm{clip}(z, -c, c)`:

.. math::

    S^+_n = \\max(0, S^+_{n-1} + \\tilde z_n - k), \\qquad
    S^-_n = \\max(0, S^-_{n-1} - \\tilde z_n - k),

and the test alarms when :math:`S^\\pm_n > h`, then restarts from 0. ``upper`` alarms on
responses larger than the model expects (a stiffness loss), ``lower`` on smaller ones. The
reference :math:`k = 1` is tuned to shifts of :math:`2` standard deviations; the threshold
:math:`h = 6` gives an in-control average run length of about :math:`8 \\times 10^5` passages
per side (:func:`siegmund_run_length`); clipping at :math:`c = 4` keeps one faulty reading
from alarming alone. docs/monitoring.md gives the reasoning and the measured rates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

Direction = Literal["upper", "lower"]


@dataclass(frozen=True)
class CusumParams:
    """Reference ``k``, threshold ``h`` and clip ``c``, in units of z."""

    reference: float = 1.0
    threshold: float = 6.0
    clip: float = 4.0


@dataclass(frozen=True)
class CusumState:
    """Statistics after ``n_passages`` residuals."""

    upper: float = 0.0
    lower: float = 0.0
    n_passages: int = 0


def step(
    state: CusumState, z: float, params: CusumParams
) -> tuple[CusumState, list[tuple[Direction, float]]]:
    """The state after residual ``z``, and each side that crossed ``h`` with the statistic
    that crossed (that side then restarts from 0)."""
    clipped = max(-params.clip, min(params.clip, z))
    upper = max(0.0, state.upper + clipped - params.reference)
    lower = max(0.0, state.lower - clipped - params.reference)
    crossed: list[tuple[Direction, float]] = []
    if upper > params.threshold:
        crossed.append(("upper", upper))
        upper = 0.0
    if lower > params.threshold:
        crossed.append(("lower", lower))
        lower = 0.0
    return CusumState(upper, lower, state.n_passages + 1), crossed


def siegmund_run_length(shift: float, params: CusumParams) -> float:
    """Siegmund's approximation of one side's average run length, passages, when z has mean
    ``shift`` and unit variance (clipping ignored):
    :math:`(e^{-2\\Delta b} + 2\\Delta b - 1) / (2\\Delta^2)`, :math:`\\Delta = \\delta - k`,
    :math:`b = h + 1.166`."""
    delta = shift - params.reference
    b = params.threshold + 1.166
    if abs(delta) < 1e-9:
        return b * b
    return (math.exp(-2 * delta * b) + 2 * delta * b - 1) / (2 * delta * delta)
