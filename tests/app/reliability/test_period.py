"""The period and system quadratures on synthetic response models with known integrals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, special, stats

from app.bounds import Bounds
from app.reliability.inputs import InputModel
from app.reliability.marginals import Marginal, Normal, make_marginal
from app.reliability.period import any_exceedance_per_passage, period_probabilities

FEATURES = ("elastic_modulus_pa", "damping_ratio", "carbody_mass_kg", "speed_kmh")
ANYWHERE = Bounds(-1e15, 1e15)
#: ln y = SLOPE * u_E + SPEED_SLOPE * u_v, scatter SIGMA_A, E ~ N(0, 1), speed ~ N(0, 1).
SLOPE, SPEED_SLOPE, SIGMA_A = 0.8, 0.3, 0.5


def _pdf(u: float) -> float:
    return math.exp(-0.5 * u * u) / math.sqrt(2.0 * math.pi)


def _inputs() -> InputModel:
    marginals = {}
    for name in ("elastic_modulus_pa", "speed_kmh"):
        m = make_marginal(name, Normal(mean=0.0, std=1.0), ANYWHERE)
        assert isinstance(m, Marginal)
        marginals[name] = m
    return InputModel(FEATURES, marginals, {"damping_ratio": 0.02, "carbody_mass_kg": 4e4},
                      scatter=True)


def _predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mu = SLOPE * x[:, 0] + SPEED_SLOPE * x[:, 3]
    return np.column_stack([mu, 0.5 * mu]), np.full((len(x), 2), SIGMA_A)


@pytest.mark.parametrize("n_passages", [1.0, 100.0, 36_500.0])
def test_period_probability_equals_the_integral(n_passages: float) -> None:
    log_limit = 3.0
    result = period_probabilities(_predict, _inputs(), [0], {0: log_limit}, {0: 0.0},
                                  n_passages)[0]
    # given u_E the passage variables integrate exactly: ln y ~ N(SLOPE u, SPEED^2 + SIGMA^2)
    s = math.hypot(SPEED_SLOPE, SIGMA_A)

    def hit(u: float) -> float:
        p = float(special.ndtr((SLOPE * u - log_limit) / s))
        hit = 1.0 if p >= 1.0 else -math.expm1(n_passages * math.log1p(-p))
        return hit * _pdf(u)

    expected, _ = integrate.quad(hit, -12, 12, epsabs=1e-16, limit=200)
    # Gauss-Hermite converges slowly where 1 - (1 - p)^N saturates: 0.2 % at N = 100, 1.4 %
    # at N = 36 500 with the 32 E nodes (0.45 % with 64; docs/reliability.md)
    assert result.period == pytest.approx(expected, rel=1e-3 if n_passages == 1 else 0.02)
    # per passage: ln y ~ N(0, SLOPE^2 + SPEED^2 + SIGMA^2)
    total = math.sqrt(SLOPE**2 + SPEED_SLOPE**2 + SIGMA_A**2)
    assert result.per_passage == pytest.approx(stats.norm.sf(log_limit / total), rel=1e-3)


def test_a_rule_centred_at_the_design_state_gives_the_same_integral() -> None:
    args = (_predict, _inputs(), [0], {0: 3.0}, {0: 0.0}, 36_500.0)
    centred = period_probabilities(*args)[0].period
    shifted = period_probabilities(*args, state_centre={"elastic_modulus_pa": 2.5})[0].period
    assert shifted == pytest.approx(centred, rel=0.04)  # each within 2 % of the integral


def test_any_exceedance_of_two_criteria() -> None:
    """Column 1 is half of column 0 in the log: P(any) against a 2-D integral of
    1 - P(safe 0) P(safe 1) over (u_E, u_v)."""
    limits = {0: 2.5, 1: 1.0}
    got = any_exceedance_per_passage(_predict, _inputs(), [0, 1], limits)

    def f(v: float, u: float) -> float:
        mu = SLOPE * u + SPEED_SLOPE * v
        safe = (special.ndtr((limits[0] - mu) / SIGMA_A)
                * special.ndtr((limits[1] - 0.5 * mu) / SIGMA_A))
        return float(1.0 - safe) * _pdf(u) * _pdf(v)

    expected, _ = integrate.dblquad(f, -10, 10, -10, 10, epsabs=1e-12)
    assert got == pytest.approx(expected, rel=1e-3)
