"""Ladder item 4 (VBI-2D sprung mass) and item 5 (iterative vs coupled)."""

import numpy as np
import pytest

from simcore.config import PassageConfig
from simcore.coupling.sprung_mass import solve_sprung_mass_iterative
from simcore.errors import ConvergenceError
from simcore.passage import run_passage

VBI_2D = {
    "bridge": {"span_m": 25.0, "elastic_modulus_pa": 3.5e10, "inertia_vertical_m4": 1.3901,
               "area_m2": 18358 / 2500, "density_kg_m3": 2500, "extra_mass_kg_m": 0.0,
               "damping_ratio": 0.0, "track_eccentricity_m": 0.0},
    "train": {"model": "sprung_mass", "mass_kg": 5750.0, "stiffness_n_m": 1.595e6,
              "damping_n_s_m": 0.0},
    "speed_kmh": 90.0,
}


def _config(case, **solver):
    return PassageConfig.model_validate({**case, "solver": solver})


@pytest.mark.parametrize("method", ["iterative", "coupled"])
def test_vbi_2d_peak(method):
    result = run_passage(_config(VBI_2D, method=method, tolerance=1e-4))
    i = int(np.argmax(result.midspan_displacement_m))
    assert result.midspan_displacement_m[i] == pytest.approx(0.41855e-3, rel=5e-3), (
        f"{method}: peak {1e3 * result.midspan_displacement_m[i]:.5f} mm vs 0.41855 mm")
    assert result.time_s[i] == pytest.approx(0.436, abs=2e-3), f"time of peak {result.time_s[i]}"


@pytest.mark.parametrize("case", [VBI_2D, {"train": {"model": "sprung_mass",
                                                     "damping_n_s_m": 2.0e4}}])
def test_iterative_and_coupled_agree(case):
    it = run_passage(_config(case, method="iterative", tolerance=1e-8))
    co = run_passage(_config(case, method="coupled"))
    scale = np.abs(co.midspan_displacement_m).max()
    np.testing.assert_allclose(it.midspan_displacement_m, co.midspan_displacement_m, rtol=0,
                               atol=1e-6 * scale, err_msg="iterative vs coupled history")
    np.testing.assert_allclose(it.wheel_forces_n, co.wheel_forces_n, rtol=1e-6, atol=1e-3,
                               err_msg="iterative vs coupled contact force")


def test_iteration_at_the_default_tolerance_matches_the_coupled_solver():
    """The 1 % tolerance applies to the dynamic part of the contact force, so the iterated
    vehicle acceleration (|P - m g| / m) and deflection are within 1 % of the coupled answer;
    against the total force (mostly m g) the iteration stopped after one bridge run."""
    it = run_passage(_config(VBI_2D, method="iterative")).summary()
    co = run_passage(_config(VBI_2D, method="coupled")).summary()
    assert it["iterations"] >= 2, f"one bridge run cannot capture the interaction: {it}"
    for key in ("max_vehicle_acceleration_m_s2", "max_midspan_displacement_m"):
        assert it[key] == pytest.approx(co[key], rel=0.01), (
            f"{key}: iterative {it[key]:.6g} vs coupled {co[key]:.6g}")
    assert co["max_vehicle_acceleration_m_s2"] == pytest.approx(0.0301, rel=0.01), (
        "VBI-2D vehicle acceleration (coupled)")


def test_iteration_converges_in_a_few_loops():
    result = run_passage(_config({"train": {"model": "sprung_mass"}}, method="iterative"))
    assert result.converged and result.iterations <= 4, f"{result.iterations} iterations"
    assert result.residuals[-1] < 0.01, f"final residual {result.residuals[-1]}"
    assert len(result.iteration_midspan_displacement_m) == result.iterations, "one run each"


def test_iteration_limit_raises_convergence_error():
    with pytest.raises(ConvergenceError) as info:
        solve_sprung_mass_iterative(_config(VBI_2D, tolerance=1e-12, max_iterations=2))
    assert info.value.iterations == 2 and len(info.value.residuals) == 2, "history reported"
