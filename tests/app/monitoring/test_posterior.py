"""Grid posterior pieces against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from app.monitoring import posterior
from app.monitoring.posterior import StateGrid
from app.monitoring.residuals import SensorNoise
from app.surrogate import Surrogate
from tests.app.conftest import SHIPPED_MODELS


def test_accumulated_log_likelihood_equals_the_normal_log_densities() -> None:
    grid = StateGrid.over((27e9, 42e9), (0.01, 0.035))
    rng = np.random.default_rng(3)
    sums = np.zeros((len(posterior.SUMS), *grid.shape))
    noise = SensorNoise(absolute=1e-5, relative=0.02)
    expected = np.zeros(grid.shape)
    mus = []
    for _ in range(5):
        y = float(rng.uniform(5e-4, 9e-4))
        mu = rng.normal(np.log(7e-4), 0.1, grid.shape)
        sa = rng.uniform(0.02, 0.05, grid.shape)
        # independent: ln y ~ N(mu, sa^2 + se^2 + (a/y)^2 + r^2); the constant is dropped
        scale = np.sqrt(sa**2 + 0.03**2 + (1e-5 / y) ** 2 + 0.02**2)
        expected += stats.norm.logpdf(np.log(y), mu, scale) + 0.5 * np.log(2 * np.pi)
        mus.append(mu)
        posterior.accumulate(sums, y, mu.copy(), sa.copy(), 0.03, noise)
    np.testing.assert_allclose(sums[0], expected, rtol=1e-12)
    np.testing.assert_allclose(sums[1], np.sum(mus, axis=0), rtol=1e-12)


def test_systematic_floor_of_a_response_inverse_in_e() -> None:
    grid = StateGrid.over((27e9, 42e9), (0.01, 0.035))
    e, _ = np.meshgrid(grid.elastic_modulus_pa, grid.damping_ratio, indexing="ij")
    mu = np.log(1e7 / e)  # static deflection ~ 1/E: J = (-1, 0)
    cov = posterior.systematic_covariance({"d": mu}, {"d": 0.03}, grid, (100, 10), (0.08, 0.15))
    # closed form: information 1/0.03^2 + 1/0.08^2 along ln E, the prior's alone along damping
    assert cov[0, 0] == pytest.approx(1 / (1 / 0.03**2 + 1 / 0.08**2), rel=1e-6)
    assert cov[1, 1] == pytest.approx(0.15**2, rel=1e-6)


def test_widening_adds_the_variances() -> None:
    nodes = np.linspace(27e9, 42e9, 241)
    density = stats.norm.pdf(nodes, 33e9, 0.3e9)
    m = posterior.marginal(posterior.widened(density, nodes, 0.4e9), nodes)
    assert m.std == pytest.approx(0.5e9, rel=0.01)  # sqrt(0.3^2 + 0.4^2)
    assert m.mean == pytest.approx(33e9, rel=1e-6)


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
