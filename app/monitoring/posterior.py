"""Grid posterior of the bridge's E and damping from measured passages.

The state :math:`\\theta = (E, \\zeta)` lives on a fixed grid over the model's validated
ranges. For a measured response :math:`y_m` of output :math:`o` the log-scale residual is
:math:`r(\\theta) = \\ln y_m - \\mu_o(\\theta)` with variance
:math:`v(\\theta) = \\sigma_a^2(\\theta) + \\sigma_e^2 + \\sigma_n^2` (irregularity scatter,
surrogate error and sensor noise; :mod:`app.monitoring.residuals`). The surrogate's error is
also counted once more as a bias :math:`b_o \\sim N(0, \\sigma_e^2)` shared by all passages of
the bridge, integrated out analytically:

.. math::

    \\ln L_o(\\theta) = A + \\frac{\\sigma_e^2 S_1^2}{2 (1 + \\sigma_e^2 S_0)}
    - \\tfrac12 \\ln(1 + \\sigma_e^2 S_0), \\quad
    A = -\\tfrac12 \\sum_i \\Big(\\frac{r_i^2}{v_i} + \\ln v_i\\Big), \\;
    S_0 = \\sum_i \\frac{1}{v_i}, \\; S_1 = \\sum_i \\frac{r_i}{v_i}.

Each passage adds to the three sums :math:`(A, S_0, S_1)` per grid point, so the update is
additive and order-free. The card does not say how its :math:`\\sigma_e` splits into a part
shared by a bridge's passages and a part that varies between them; counting it fully in both
is the conservative choice (docs/monitoring.md shows the coverage it buys). The posterior is
the inspected state's Normal prior (truncated to the grid) times :math:`\\prod_o L_o`.

The surrogate runs on a coarse grid per passage; :math:`\\mu` and :math:`\\sigma_a` are
carried to the fine grid by cubic splines (tensor product, precomputed matrices).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from app.monitoring.residuals import log_noise_variance

#: Grid sizes: coarse (surrogate runs) and fine (posterior) in E and in damping.
COARSE_E, COARSE_DAMPING = 31, 6
FINE_E, FINE_DAMPING = 241, 21
#: Accumulated sums per grid point, in this order along axis 0 of a contribution.
SUMS = ("a", "s0", "s1")
#: A posterior standard deviation below this fraction of the prior's counts as identified.
IDENTIFIED_STD_RATIO = 0.7

STATE_FEATURES = ("elastic_modulus_pa", "damping_ratio")


def _spline_matrix(coarse: np.ndarray, fine: np.ndarray) -> np.ndarray:
    """``(len(fine), len(coarse))`` matrix of not-a-knot cubic-spline interpolation."""
    return np.asarray(CubicSpline(coarse, np.eye(len(coarse)), axis=0)(fine))


@dataclass(frozen=True)
class StateGrid:
    """Coarse and fine grids over E (Pa) and damping (1), and the spline maps between them."""

    coarse_e: np.ndarray
    coarse_damping: np.ndarray
    elastic_modulus_pa: np.ndarray
    damping_ratio: np.ndarray
    e_map: np.ndarray
    damping_map: np.ndarray

    @classmethod
    def over(cls, e_range: tuple[float, float], damping_range: tuple[float, float]) -> StateGrid:
        """Uniform grids over the closed ranges (the model's validated E and damping)."""
        coarse_e = np.linspace(*e_range, COARSE_E)
        coarse_d = np.linspace(*damping_range, COARSE_DAMPING)
        fine_e = np.linspace(*e_range, FINE_E)
        fine_d = np.linspace(*damping_range, FINE_DAMPING)
        return cls(coarse_e, coarse_d, fine_e, fine_d,
                   _spline_matrix(coarse_e, fine_e), _spline_matrix(coarse_d, fine_d))

    @property
    def shape(self) -> tuple[int, int]:
        """Fine grid shape ``(n_e, n_damping)``."""
        return len(self.elastic_modulus_pa), len(self.damping_ratio)

    def coarse_rows(self, fixed: Mapping[str, float], features: Sequence[str]) -> np.ndarray:
        """Surrogate input rows over the coarse grid (E-major), other features ``fixed``."""
        e, d = np.meshgrid(self.coarse_e, self.coarse_damping, indexing="ij")
        columns = {"elastic_modulus_pa": e.ravel(), "damping_ratio": d.ravel()}
        n = e.size
        return np.column_stack([columns[f] if f in columns else np.full(n, fixed[f])
                                for f in features])

    def refine(self, coarse: np.ndarray) -> np.ndarray:
        """Values ``(..., n_coarse_e * n_coarse_damping)`` (E-major) on the fine grid,
        ``(..., n_e, n_damping)``."""
        grid = coarse.reshape(*coarse.shape[:-1], len(self.coarse_e), len(self.coarse_damping))
        return (self.e_map @ grid) @ self.damping_map.T


def contribution(
    measured: float,
    log_location: np.ndarray,
    log_scale_passage: np.ndarray,
    surrogate_log_std: float,
    noise: Mapping[str, float],
) -> np.ndarray:
    """One measurement's ``(3, n_e, n_damping)`` sums ``(A, S0, S1)`` (module docstring).

    ``log_location`` and ``log_scale_passage`` are :math:`\\mu` and :math:`\\sigma_a` on the
    fine grid.
    """
    v = log_scale_passage**2 + surrogate_log_std**2 + log_noise_variance(measured, noise)
    r = np.log(measured) - log_location
    inv = 1.0 / v
    return np.stack([-0.5 * (r * r * inv + np.log(v)), inv, r * inv])


def log_likelihood(sums: np.ndarray, surrogate_log_std: float) -> np.ndarray:
    """:math:`\\ln L_o` on the fine grid from accumulated ``(A, S0, S1)``, the shared bias
    integrated out."""
    a, s0, s1 = sums
    se2 = surrogate_log_std**2
    return a + 0.5 * se2 * s1 * s1 / (1.0 + se2 * s0) - 0.5 * np.log1p(se2 * s0)


@dataclass(frozen=True)
class Marginal:
    """One parameter's posterior (or prior) summary on the grid."""

    mean: float
    std: float
    ci95: tuple[float, float]
    at_domain_boundary: bool


def marginal(weights: np.ndarray, nodes: np.ndarray) -> Marginal:
    """Mean, std and central 95 % interval of a discrete density on uniform ``nodes``
    (cumulative mass at the nodes' midpoints, linear in between)."""
    p = weights / weights.sum()
    mean = float(p @ nodes)
    std = float(np.sqrt(max(p @ (nodes - mean) ** 2, 0.0)))
    cdf = np.cumsum(p) - 0.5 * p
    lo, hi = (float(np.interp(q, cdf, nodes)) for q in (0.025, 0.975))
    edge = nodes[1] - nodes[0]
    boundary = lo <= nodes[0] + edge or hi >= nodes[-1] - edge
    return Marginal(mean, std, (lo, hi), boundary)


def log_prior(grid: StateGrid, means: Sequence[float], stds: Sequence[float]) -> np.ndarray:
    """Independent Normal priors of E and damping on the fine grid (truncated by the grid)."""
    e = (grid.elastic_modulus_pa - means[0]) / stds[0]
    d = (grid.damping_ratio - means[1]) / stds[1]
    return -0.5 * (e[:, None] ** 2 + d[None, :] ** 2)


def normalised(log_density: np.ndarray) -> np.ndarray:
    """Weights summing to 1 from an unnormalised log density."""
    w = np.exp(log_density - np.max(log_density))
    return w / w.sum()
