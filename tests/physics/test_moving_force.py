"""Ladder item 3 (Fryba moving force) and mesh / mode-count convergence."""

import numpy as np
import pytest

from simcore.config import Car31Train, PassageConfig
from simcore.constants import G
from simcore.passage import run_passage
from simcore.vehicle.axles import axle_layout

SPAN, E_SOFT, INERTIA, MASS = 23.1, 3.0e9, 6.78, 2500 * 8.494 + 16000
#: Fryba's dynamic amplification of mid-span deflection, undamped, peak while the force is on.
FRYBA_DAF = {0.1: 1.097, 0.25: 1.258, 0.3: 1.411, 0.5: 1.705, 0.618: 1.732, 1.0: 1.548}


@pytest.mark.parametrize("alpha", sorted(FRYBA_DAF))
def test_fryba_daf(alpha):
    # 2D-equivalent beam (no eccentricity) softened to f1 = 2.18 Hz so alpha = 1 stays < 600 km/h
    f1 = np.pi / (2 * SPAN**2) * np.sqrt(E_SOFT * INERTIA / MASS)
    speed = 2 * alpha * f1 * SPAN
    config = PassageConfig.model_validate({
        "bridge": {"elastic_modulus_pa": E_SOFT, "damping_ratio": 0.0,
                   "track_eccentricity_m": 0.0, "n_elements": 20},
        "train": {"model": "moving_force", "axle_positions_m": [0.0], "axle_loads_n": [1e5]},
        "speed_kmh": 3.6 * speed,
        "solver": {"n_modes": 30, "dt_s": SPAN / speed / 400},
    })
    result = run_passage(config)
    on = result.time_s <= SPAN / speed
    static = 1e5 * SPAN**3 / (48 * E_SOFT * INERTIA)
    daf = result.midspan_displacement_m[on].max() / static
    assert daf == pytest.approx(FRYBA_DAF[alpha], rel=2e-3), f"DAF at alpha={alpha}: {daf:.4f}"


def test_default_train_axles_and_loads():
    positions, loads = axle_layout(Car31Train())
    assert positions.size == 32, "8 cars x 4 axles"
    np.testing.assert_allclose(positions[:5], [0.0, 2.5, 17.36, 19.86, 25.0], atol=1e-12,
                               err_msg="2 d1 = 2.5 m wheelbase, 2 d2 = 17.36 m, car 25 m")
    np.testing.assert_allclose(loads, (40000 + 2 * 3200 + 4 * 2400) * G / 4, rtol=1e-12,
                               err_msg="(Mc + 2 Mb + 4 Mw) g / 4")


def _train(**solver):
    return PassageConfig.model_validate({"train": {"model": "moving_force"},
                                         "solver": solver})


def test_halving_element_size_changes_displacement_below_half_percent():
    coarse = run_passage(_train()).summary()["max_midspan_displacement_m"]
    cfg = _train().model_copy(update={"bridge": _train().bridge.model_copy(
        update={"n_elements": 40})})
    fine = run_passage(cfg).summary()["max_midspan_displacement_m"]
    assert fine == pytest.approx(coarse, rel=5e-3), f"20 vs 40 elements: {coarse} vs {fine}"


def test_mode_count_converges_to_full_fe():
    modal = run_passage(_train(n_modes=12)).summary()
    full = run_passage(_train(n_modes=None)).summary()
    assert modal["max_midspan_displacement_m"] == pytest.approx(
        full["max_midspan_displacement_m"], rel=5e-3), "12 modes vs full FE displacement"
    assert modal["max_deck_acceleration_m_s2"] == pytest.approx(
        full["max_deck_acceleration_m_s2"], rel=2e-2), "12 modes vs full FE acceleration"
    assert full["solver"]["basis"] == "full_fe", "n_modes = null solves the full FE system"


def test_eccentric_track_twists_the_girder():
    s = run_passage(_train()).summary()
    assert s["max_midspan_displacement_under_track_m"] > 1.05 * s["max_midspan_displacement_m"], (
        "loads 2.5 m off the axis must add torsion under the track")
