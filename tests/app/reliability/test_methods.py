"""Reliability methods against limit states with known answers (no surrogate involved).

Linear limit states in Gaussian variables have the exact answer :math:`P = \\Phi(-\\beta)`;
the curved one is checked against numerical integration and a 1e7-sample crude Monte Carlo.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, special

from app.reliability import methods

#: Direction of the linear limit states (unit vector in 5 standard normal variables).
DIRECTION = np.array([0.6, 0.8, 0.0, 0.0, 0.0])


def linear(beta: float) -> methods.LimitState:
    """:math:`g = \\beta - a \\cdot u`, exactly :math:`P = \\Phi(-\\beta)`."""
    return lambda u: beta - u @ DIRECTION


def inside(estimate: methods.Estimate, exact: float) -> bool:
    assert estimate.interval is not None
    low, high = estimate.interval
    return low <= exact <= high


@pytest.mark.parametrize("beta", [3.0, 5.0, 7.0])
def test_form_is_exact_on_a_linear_limit_state(beta: float) -> None:
    result = methods.form(linear(beta), 5)
    assert result.converged
    assert result.reliability_index == pytest.approx(beta, rel=1e-6)
    assert result.design_point == pytest.approx(beta * DIRECTION, abs=1e-4)
    assert (result.alpha**2) == pytest.approx(DIRECTION**2, abs=1e-6)  # importance factors
    # SORM of a plane has zero curvatures: FORM's value
    assert methods.sorm(linear(beta), result).probability == pytest.approx(
        result.probability, rel=1e-6)


@pytest.mark.parametrize("beta", [3.0, 5.0, 7.0])
def test_importance_sampling_contains_phi_minus_beta(beta: float) -> None:
    g = linear(beta)
    first = methods.form(g, 5)
    assert first.design_point is not None
    result = methods.importance_sampling(g, first.design_point, np.random.default_rng(0), 0.05,
                                         10**6)
    exact = float(special.ndtr(-beta))
    assert result.converged and result.cov is not None and result.cov <= 0.05
    assert inside(result, exact), (result.interval, exact)


@pytest.mark.parametrize("beta", [3.0, 5.0, 7.0])
def test_subset_simulation_contains_phi_minus_beta(beta: float) -> None:
    result = methods.subset_simulation(linear(beta), 5, np.random.default_rng(0),
                                       n_per_level=4000)
    exact = float(special.ndtr(-beta))
    assert result.cov is not None
    # levels: about log10(1/P), each with p0 = 0.1
    assert result.n_evaluations == pytest.approx(4000 * (1 + 0.9 * math.ceil(-math.log10(exact))),
                                                 rel=0.35)
    assert inside(result, exact), (result.interval, exact)


def test_crude_monte_carlo_contains_phi_minus_3_and_stops_at_the_target() -> None:
    exact = float(special.ndtr(-3.0))
    result = methods.crude_monte_carlo(linear(3.0), 5, 10**6, np.random.default_rng(0),
                                       target_cov=0.05)
    assert inside(result, exact)
    assert result.cov is not None and result.cov <= 0.05
    # (1 - p) / (p cov^2) = 2.96e5 samples are enough; sampling stops at the next chunk
    assert result.n_evaluations < 600_000


CURVATURE = 0.2


def parabolic(u: np.ndarray) -> np.ndarray:
    """:math:`g = 3 - u_1 + \\kappa u_2^2 / 2`: curved away from the origin."""
    return 3.0 - u[:, 0] + 0.5 * CURVATURE * u[:, 1] ** 2


def test_curved_limit_state_against_integration_and_1e7_crude_monte_carlo() -> None:
    # exact: P = E_u2[Phi(-(3 + kappa u2^2 / 2))], one-dimensional integral
    exact, _ = integrate.quad(
        lambda x: special.ndtr(-(3.0 + 0.5 * CURVATURE * x * x)) * math.exp(-0.5 * x * x)
        / math.sqrt(2 * math.pi), -30, 30, epsabs=1e-14)
    crude = methods.crude_monte_carlo(parabolic, 2, 10**7, np.random.default_rng(1))
    assert inside(crude, exact)
    first = methods.form(parabolic, 2)
    assert first.reliability_index == pytest.approx(3.0, rel=1e-6)
    # FORM ignores the curvature (+29 %); SORM (Hohenbichler-Rackwitz) is within 2 %
    assert first.probability / exact == pytest.approx(1.29, abs=0.02)
    second = methods.sorm(parabolic, first)
    assert second.probability == pytest.approx(exact, rel=0.02)
    rng = np.random.default_rng(2)
    assert first.design_point is not None
    sampled = methods.importance_sampling(parabolic, first.design_point, rng, 0.02, 10**6)
    subset = methods.subset_simulation(parabolic, 2, rng, n_per_level=5000)
    for estimate in (sampled, subset):
        assert inside(estimate, exact), (estimate.method, estimate.interval, exact)
        assert crude.interval is not None and estimate.interval is not None
        assert estimate.interval[0] <= crude.interval[1] and crude.interval[0] <= \
            estimate.interval[1]


def test_a_limit_state_failing_at_the_origin_has_a_negative_index() -> None:
    result = methods.form(linear(-1.0), 5)
    assert result.reliability_index == pytest.approx(-1.0, rel=1e-6)
    assert result.probability == pytest.approx(float(special.ndtr(1.0)), rel=1e-9)


def test_two_failure_regions_found_by_the_directional_search() -> None:
    """A series system of two orthogonal planes at beta 4 and 4.3: FORM from the origin finds
    one; importance sampling around both (the search finds the second) gets the exact
    :math:`1 - (1 - \\Phi(-4))(1 - \\Phi(-4.3))`."""
    a1, a2 = np.eye(5)[0], np.eye(5)[1]

    def g(u: np.ndarray) -> np.ndarray:
        return np.minimum(4.0 - u @ a1, 4.3 - u @ a2)

    exact = 1.0 - (1.0 - special.ndtr(-4.0)) * (1.0 - special.ndtr(-4.3))
    rng = np.random.default_rng(0)
    points, n = methods.search_surface(g, 5, rng)
    assert n == 4000 * 40 + 1
    norms = sorted(float(np.linalg.norm(p)) for p in points)
    assert norms[0] == pytest.approx(4.0, abs=0.3)
    directions = np.array([p / np.linalg.norm(p) for p in points])
    assert np.max(directions @ a1) > 0.9 and np.max(directions @ a2) > 0.9
    single = methods.importance_sampling(g, 4.0 * a1, rng, 0.03, 10**6)
    assert single.probability < 0.85 * exact  # one region only: about Phi(-4) / exact = 0.73
    both = methods.importance_sampling(g, np.array(points), rng, 0.03, 10**6)
    assert inside(both, exact), (both.interval, exact)
