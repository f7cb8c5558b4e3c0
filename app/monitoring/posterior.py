"""Grid posterior of the bridge's E and damping from measured passages.

The state :math:`\\theta = (E, \\zeta)` lives on a fixed grid over the model's validated
ranges. For a measured response :math:`y_m` of output :math:`o` the likelihood is one
passage's predictive distribution with the sensor noise (:mod:`app.monitoring.residuals`):
:math:`\\ln y_m \\sim N(\\mu_o(\\theta), v)`,
:math:`v = \\sigma_a^2(\\theta) + \\sigma_e^2 + \\sigma_n^2`. Passages are independent given
:math:`\\theta`, so each adds its log density to a sum per grid point (order-free, additive);
the posterior is the inspected state's Normal prior (truncated to the grid) times the
likelihood.

That is the *statistical* uncertainty; it shrinks like :math:`1/\\sqrt{n}`. The surrogate's
own error is systematic for a bridge (the same network answers every passage), so it bounds
how precisely any number of passages can name :math:`\\theta`: an output error
:math:`\\sigma_{e,o}` moves the best-fitting state by
:math:`J^{-1} b`, with :math:`J_{o,j} = \\partial \\bar\\mu_o / \\partial \\ln \\theta_j`
the sensitivity of the passages' mean log response. Its covariance on the log scale,

.. math::  \\Sigma_{sys} = (J^T \\Sigma_e^{-1} J + P_0^{-1})^{-1},

(:math:`P_0` the prior's log-scale covariance, which bounds directions the data do not
inform) is added to the posterior by convolving each marginal with
:math:`N(0, \\theta^2 \\Sigma_{sys,jj})` (:func:`systematic_covariance`). docs/monitoring.md
shows why (the statistical posterior alone covered the true E in half of the repeats at
E = 0.85 x nominal) and what coverage the floor buys.

The surrogate runs on a coarse grid per passage; :math:`\\mu` and :math:`\\sigma_a` are
carried to the fine grid by cubic splines (tensor product, precomputed matrices).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from app.monitoring.residuals import SensorNoise, log_noise_variance

#: Grid sizes: coarse (surrogate runs) and fine (posterior) in E and in damping.
COARSE_E, COARSE_DAMPING = 31, 6
FINE_E, FINE_DAMPING = 241, 21
#: Accumulated sums per grid point, in this order along axis 0: the log likelihood and the
#: sum of the passages' mu (for the sensitivities J).
SUMS = ("log_likelihood", "mu")
#: Smallest surrogate error (log scale) used for the systematic floor (cards may state 0).
MIN_SURROGATE_LOG_STD = 0.005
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
        n = len(self.coarse_e) * len(self.coarse_damping)
        columns = {"elastic_modulus_pa": np.repeat(self.coarse_e, len(self.coarse_damping)),
                   "damping_ratio": np.tile(self.coarse_damping, len(self.coarse_e))}
        rows = np.empty((n, len(features)))
        for j, f in enumerate(features):
            rows[:, j] = columns[f] if f in columns else fixed[f]
        return rows

    def refine(self, coarse: np.ndarray) -> np.ndarray:
        """Values ``(..., n_coarse_e * n_coarse_damping)`` (E-major) on the fine grid,
        ``(..., n_e, n_damping)``."""
        grid = coarse.reshape(*coarse.shape[:-1], len(self.coarse_e), len(self.coarse_damping))
        return (self.e_map @ grid) @ self.damping_map.T


def accumulate(
    sums: np.ndarray,
    measured: float,
    log_location: np.ndarray,
    log_scale_passage: np.ndarray,
    surrogate_log_std: float,
    noise: SensorNoise,
) -> None:
    """Add one measurement to ``sums`` ``(2, n_e, n_damping)`` in place (:data:`SUMS`).

    ``log_location`` and ``log_scale_passage`` are :math:`\\mu` and :math:`\\sigma_a` on
    the fine grid (``log_scale_passage`` is overwritten: scratch space). The log density
    drops the constant :math:`-\\frac12 \\ln 2\\pi`.
    """
    sums[1] += log_location
    v = np.square(log_scale_passage, out=log_scale_passage)
    v += surrogate_log_std**2 + log_noise_variance(measured, noise)
    r = np.log(measured) - log_location
    r *= r
    r /= v
    r += np.log(v)
    r *= -0.5
    sums[0] += r


def systematic_covariance(
    mean_mu: Mapping[str, np.ndarray],
    surrogate_log_std: Mapping[str, float],
    grid: StateGrid,
    at: tuple[int, int],
    prior_log_std: tuple[float, float],
) -> np.ndarray:
    """:math:`\\Sigma_{sys}` (2 x 2, log scale of E and damping) at grid index ``at``.

    ``mean_mu`` holds each measured output's mean :math:`\\mu` over the passages on the fine
    grid; its derivatives in :math:`\\ln E` and :math:`\\ln \\zeta` are the sensitivities.
    """
    info = np.diag([1.0 / prior_log_std[0] ** 2, 1.0 / prior_log_std[1] ** 2])
    ln_e, ln_d = np.log(grid.elastic_modulus_pa), np.log(grid.damping_ratio)
    for output, mu in mean_mu.items():
        d_e, d_d = np.gradient(mu, ln_e, ln_d)
        j = np.array([d_e[at], d_d[at]])
        info += np.outer(j, j) / max(surrogate_log_std[output], MIN_SURROGATE_LOG_STD) ** 2
    return np.asarray(np.linalg.inv(info))


def widened(weights: np.ndarray, nodes: np.ndarray, std: float) -> np.ndarray:
    """A marginal density on uniform ``nodes`` convolved with :math:`N(0, std^2)`
    (absolute units; mass pushed past the grid's ends is dropped, then renormalised)."""
    step = nodes[1] - nodes[0]
    if std < 0.05 * step:
        return weights / weights.sum()
    half = int(np.ceil(5 * std / step))
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) * step / std) ** 2)
    out = np.convolve(weights / weights.sum(), kernel / kernel.sum(), mode="full")
    out = out[half: half + len(weights)]
    return out / out.sum()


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
