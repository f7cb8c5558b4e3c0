"""car31 train-bridge passage: ladder items 5 and the issue-3 checks (iterative vs coupled,
equilibrium, symmetry, stiff-car limit, convergence, time step)."""

import numpy as np
import pytest

from simcore.config import PassageConfig
from simcore.constants import G
from simcore.coupling.car31 import solve_car31_coupled, solve_car31_iterative
from simcore.coupling.moving_force import solve_moving_force
from simcore.errors import ConvergenceError
from simcore.passage import run_passage
from tests.coupling.test_car31_regression import load_pinned, rtol

SMOOTH = {"spectrum": "none"}


def config(**parts) -> PassageConfig:
    return PassageConfig.model_validate(parts)


@pytest.fixture(scope="module")
def paper_case():
    return run_passage(PassageConfig())


def test_paper_case_converges_within_6_iterations(paper_case):
    s = paper_case.summary()
    assert s["converged"] and s["iterations"] <= 6, f"iterations {s['iterations']}"
    assert s["residuals"][-1] < 0.01, f"last residual {s['residuals'][-1]}"
    assert len(paper_case.iteration_midspan_displacement_m) == s["iterations"], "Fig. 3 runs"
    assert 0.5e-3 < s["max_midspan_displacement_m"] < 0.8e-3, (
        f"mid-span {s['max_midspan_displacement_m']} m vs paper Fig. 3 (about 0.6-0.7 mm)")
    pinned = load_pinned()["summary"]  # recorded from main, tests/coupling/test_car31_regression
    for key in ("max_midspan_lateral_displacement_m", "max_deck_acceleration_m_s2",
                "max_derailment_coefficient", "max_wheel_unloading_rate",
                "max_carbody_vertical_acceleration_m_s2",
                "max_carbody_lateral_acceleration_m_s2", "irregularity_vertical_std_m",
                "irregularity_torsional_mean_rad"):
        assert s[key] == pytest.approx(pinned[key], rel=rtol(key), abs=0.0), (
            f"{key}: {s[key]!r} vs pinned {pinned[key]!r}")
    assert s["wall_time_s"] > 0.0, "wall time measured"
    assert 0.0 < s["max_wheel_unloading_rate"] < 1.0, "wheel unloading rate in (0, 1)"


def test_halving_dt_changes_max_midspan_by_less_than_half_a_percent(paper_case):
    fine = run_passage(config(solver={"dt_s": 2.5e-4}))
    a, b = paper_case.midspan_displacement_m.max(), fine.midspan_displacement_m.max()
    assert abs(a / b - 1) < 5e-3, f"dt 0.5 ms: {a:.6e} m, 0.25 ms: {b:.6e} m"


def test_iterative_and_coupled_solvers_agree():
    cfg = config(train={"n_cars": 2, "approach_length_m": 40.0},
                 solver={"dt_s": 1e-3, "tolerance": 1e-4})
    it = solve_car31_iterative(cfg)
    cp = solve_car31_coupled(cfg)
    a, b = it.midspan_displacement_m.max(), cp.midspan_displacement_m.max()
    assert a == pytest.approx(b, rel=0.01), f"mid-span iterative {a:.6e} vs coupled {b:.6e}"
    on = it.wheel_forces_n > 0
    for key in ("wheel_load_left_n", "wheel_load_right_n", "wheel_lateral_left_n",
                "wheel_lateral_right_n"):
        x, y = it.extra_histories[key][on], cp.extra_histories[key][on]
        assert np.max(np.abs(x - y)) <= 0.02 * np.max(np.abs(y)), f"{key} differ by > 2 %"


INDICES = ("max_midspan_displacement_m", "max_deck_acceleration_m_s2",
           "max_wheel_unloading_rate", "max_derailment_coefficient",
           "max_carbody_vertical_acceleration_m_s2", "max_carbody_lateral_acceleration_m_s2",
           "max_midspan_lateral_displacement_m")


def test_default_tolerance_gives_every_index_within_1_percent_of_coupled():
    """The default passage with 2 cars (the 8-car case is checked by hand: docs/physics.md)."""
    cfg = config(train={"n_cars": 2})
    it = solve_car31_iterative(cfg).summary()
    cp = solve_car31_coupled(cfg).summary()
    assert it["converged"] and it["iterations"] <= 4, f"iterations {it['iterations']}"
    for key in INDICES:
        assert it[key] == pytest.approx(cp[key], rel=0.01), (
            f"{key}: iterative {it[key]:.6g} vs coupled {cp[key]:.6g}")


def test_crawling_speed_equilibrium_and_static_influence_line():
    cfg = config(speed_kmh=5.0, train={"n_cars": 1, "approach_length_m": 5.0},
                 irregularity=SMOOTH, solver={"dt_s": 5e-3})
    r = solve_car31_iterative(cfg)
    t = cfg.train
    weight = (40000.0 + 2 * t.bogie_mass_kg + 4 * t.wheelset_mass_kg) * G
    all_on = np.all(r.wheel_forces_n > 0, axis=1)
    assert all_on.any(), "the whole car must be on the bridge at some time"
    np.testing.assert_allclose(r.wheel_forces_n[all_on].sum(axis=1), weight, rtol=1e-3,
                               err_msg="wheel loads on the bridge sum to the car weight")
    b = cfg.bridge
    span, ei = b.span_m, b.elastic_modulus_pa * b.inertia_vertical_m4
    x = cfg.speed_m_s * r.time_s[:, None] - np.array([0.0, 2.5, 17.36, 19.86])[None, :]
    a = np.clip(np.minimum(x, span - x), 0.0, None)
    static = (weight / 4 * a * (3 * span**2 - 4 * a**2) / (48 * ei)).sum(axis=1)
    np.testing.assert_allclose(r.midspan_displacement_m, static, rtol=0,
                               atol=5e-3 * static.max(),
                               err_msg="mid-span at crawling speed = static influence line")


def test_centred_smooth_track_gives_no_torsion_and_no_lateral_motion():
    cfg = config(bridge={"track_eccentricity_m": 0.0}, irregularity=SMOOTH,
                 train={"n_cars": 2, "approach_length_m": 20.0})
    r = solve_car31_iterative(cfg)
    assert np.max(np.abs(r.midspan_lateral_displacement_m)) < 1e-12, "no lateral motion"
    np.testing.assert_allclose(r.midspan_displacement_under_track_m, r.midspan_displacement_m,
                               rtol=0, atol=1e-12, err_msg="no torsion of the girder")
    h = r.extra_histories
    np.testing.assert_allclose(h["wheel_load_left_n"], h["wheel_load_right_n"], rtol=0,
                               atol=1e-6, err_msg="equal left and right wheel loads")
    assert np.max(np.abs(h["wheel_lateral_left_n"])) < 1e-6, "no lateral wheel forces"
    assert r.summary()["max_carbody_lateral_acceleration_m_s2"] < 1e-9, "no car-body sway"


def test_stiff_suspension_tends_to_the_moving_force_answer():
    parts = {"speed_kmh": 150.0, "irregularity": SMOOTH}
    train = {"n_cars": 2, "approach_length_m": 20.0}
    stiff = solve_car31_iterative(config(train=train, **parts), stiffness_factor=1e3,
                                  relaxation=0.5)
    moving = solve_moving_force(config(train={**train, "model": "moving_force"}, **parts))
    a, b = stiff.midspan_displacement_m.max(), moving.midspan_displacement_m.max()
    assert a == pytest.approx(b, rel=0.02), f"stiff car31 {a:.6e} vs moving force {b:.6e} m"


def test_iteration_limit_raises_named_error():
    cfg = config(train={"n_cars": 2, "approach_length_m": 20.0}, solver={"max_iterations": 1})
    with pytest.raises(ConvergenceError) as info:
        solve_car31_iterative(cfg)
    assert info.value.iterations == 1, "iterations reported"


def test_relaxation_converges_to_the_same_answer():
    cfg = config(train={"n_cars": 2, "approach_length_m": 20.0})
    plain = solve_car31_iterative(cfg)
    relaxed = solve_car31_iterative(cfg, relaxation=0.7)
    assert relaxed.converged, "relaxed iteration converges"
    a, b = plain.midspan_displacement_m.max(), relaxed.midspan_displacement_m.max()
    assert a == pytest.approx(b, rel=5e-3), f"plain {a:.6e} vs relaxed {b:.6e}"


def test_coupled_method_dispatch():
    cfg = config(train={"n_cars": 1, "approach_length_m": 10.0}, irregularity=SMOOTH,
                 solver={"method": "coupled", "dt_s": 2e-3})
    s = run_passage(cfg).summary()
    assert s["solver"]["method"] == "coupled" and s["iterations"] == 1, "coupled via config"


def test_wheel_lift_off_is_logged(caplog):
    cfg = config(speed_kmh=420.0, irregularity={"spectrum": "german_high"},
                 train={"n_cars": 1, "approach_length_m": 60.0})
    with caplog.at_level("WARNING", logger="simcore.coupling.car31_output"):
        s = solve_car31_iterative(cfg).summary()
    assert s["min_wheel_load_n"] < 0, "this case lifts a wheel (dP/P > 1)"
    assert s["wheel_lift_off"] is True, "the summary must flag the lift-off"
    assert "lift off" in caplog.text, "loss of contact must be logged, not hidden"


def test_no_lift_off_is_flagged_false(paper_case):
    s = paper_case.summary()
    assert s["min_wheel_load_n"] > 0 and s["wheel_lift_off"] is False, (
        f"the default passage keeps contact: min wheel load {s['min_wheel_load_n']:.4g} N")


def test_results_state_the_acceleration_band_and_filter_cut_off(paper_case):
    s = paper_case.summary()
    band, cutoff = s["frequency_band_hz"][1], s["acceleration_filter_cutoff_hz"]
    assert band == pytest.approx(66.4, abs=0.05), f"band counted fully 0-f3, got {band}"
    assert cutoff == pytest.approx(1.6 * band, rel=1e-12), f"filter cut-off {cutoff}"
    assert s["solver"]["carbody_acceleration_band_hz"] == [0.0, band], "car-body band"
    assert s["solver"]["carbody_acceleration_filter_cutoff_hz"] == cutoff, "car-body cut-off"
