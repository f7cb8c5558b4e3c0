"""Grid posterior pieces against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from app.monitoring import posterior
from app.monitoring.posterior import StateGrid
from app.surrogate import Surrogate
from tests.app.conftest import SHIPPED_MODELS


def test_shared_bias_likelihood_equals_the_multivariate_normal_density() -> None:
    rng = np.random.default_rng(3)
    n, se = 7, 0.03
    r = rng.normal(0.02, 0.05, n)
    v = rng.uniform(0.001, 0.004, n)
    sums = np.array([-0.5 * np.sum(r * r / v + np.log(v)), np.sum(1 / v), np.sum(r / v)])
    ours = posterior.log_likelihood(sums, se)
    # independent: r ~ N(0, diag(v) + se^2 11^T); the constant -n/2 ln(2 pi) is dropped
    cov = np.diag(v) + se**2 * np.ones((n, n))
    exact = stats.multivariate_normal(np.zeros(n), cov).logpdf(r) + 0.5 * n * np.log(2 * np.pi)
    assert ours == pytest.approx(exact, abs=1e-9)


def test_no_surrogate_error_leaves_the_independent_likelihood() -> None:
    sums = np.array([-3.2, 900.0, 12.0])
    assert posterior.log_likelihood(sums, 0.0) == pytest.approx(-3.2, abs=1e-12)


def test_spline_maps_reproduce_a_cubic_exactly() -> None:
    grid = StateGrid.over((27e9, 42e9), (0.01, 0.035))
    e, d = np.meshgrid(grid.coarse_e / 1e10, grid.coarse_damping * 100, indexing="ij")
    fine_e, fine_d = np.meshgrid(grid.elastic_modulus_pa / 1e10, grid.damping_ratio * 100,
                                 indexing="ij")

    def cubic(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return 0.3 * x**3 - x * y + 0.2 * y**3 - 1.0

    refined = grid.refine(cubic(e, d).ravel())
    np.testing.assert_allclose(refined, cubic(fine_e, fine_d), atol=1e-9)


def test_refined_surrogate_matches_running_it_on_the_fine_grid() -> None:
    model = Surrogate(SHIPPED_MODELS / "paper-23m" / "1")
    grid = StateGrid.over((27e9, 42e9), (0.01, 0.035))
    names = [f.name for f in model.features]
    col = model.outputs.index("max_midspan_displacement_m")
    fixed = {"speed_kmh": 300.0, "carbody_mass_kg": 44000.0}
    coarse = model.predict(grid.coarse_rows(fixed, names)).log_location[:, col]
    e, d = np.meshgrid(grid.elastic_modulus_pa, grid.damping_ratio, indexing="ij")
    rows = np.column_stack([{"elastic_modulus_pa": e.ravel(), "damping_ratio": d.ravel()}.get(
        n, np.full(e.size, fixed.get(n, 0.0))) for n in names])
    direct = model.predict(rows).log_location[:, col].reshape(e.shape)
    # interpolation error well below one passage's log-scale spread (~0.05) and below the
    # surrogate's own error sigma_e = 0.028
    assert np.max(np.abs(grid.refine(coarse) - direct)) < 0.01


def test_marginal_of_a_discretised_normal() -> None:
    nodes = np.linspace(27e9, 42e9, 241)
    mean, std = 31e9, 0.4e9
    m = posterior.marginal(stats.norm.pdf(nodes, mean, std), nodes)
    assert m.mean == pytest.approx(mean, rel=1e-6)
    assert m.std == pytest.approx(std, rel=0.01)
    # grid step 62.5 MPa: quantiles within a tenth of a step
    assert m.ci95[0] == pytest.approx(mean - 1.959964 * std, abs=6e6)
    assert m.ci95[1] == pytest.approx(mean + 1.959964 * std, abs=6e6)
    assert not m.at_domain_boundary
    assert posterior.marginal(stats.norm.pdf(nodes, 27.2e9, std), nodes).at_domain_boundary
