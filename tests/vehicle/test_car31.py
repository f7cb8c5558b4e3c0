"""31-DOF car: matrices against hand-derived entries, static loads, creep scaling, stability."""

import numpy as np
import pytest

from simcore.config import Car31Train
from simcore.constants import G
from simcore.vehicle.car31 import INDEPENDENT, PRESCRIBED, Car31, mass_matrix
from simcore.vehicle.creep import CreepCoefficients
from simcore.vehicle.kinematics import DOFS
from simcore.vehicle.parameters import CarParameters
from simcore.vehicle.stability import (
    VehicleInstabilityError,
    check_stability,
    critical_speed_m_s,
)
from simcore.vehicle.train import Train31

V = 300 / 3.6


@pytest.fixture(scope="module")
def car() -> Car31:
    return Car31(CarParameters.from_config(Car31Train(), 40000.0), V)


def entry(car: Car31, a: tuple[str, str], b: tuple[str, str]) -> float:
    m, c, k = car.matrices
    i, j = INDEPENDENT.index(a), INDEPENDENT.index(b)
    return float(k[i, j])


def test_dof_counts():
    assert len(DOFS) == 31, "31 DOFs per car (paper 2.1)"
    assert len(PRESCRIBED) == 8 and len(INDEPENDENT) == 23, "wheelset bounce/roll prescribed"


def test_stiffness_entries_against_hand_derivation(car):
    t = Car31Train()
    ksv, ksh, kpv, kph = (t.secondary_vertical_stiffness_n_m, t.secondary_lateral_stiffness_n_m,
                          t.primary_vertical_stiffness_n_m, t.primary_lateral_stiffness_n_m)
    d1, d2, d4, d5 = (t.half_wheelbase_m, t.half_bogie_distance_m, t.half_primary_span_m,
                      t.half_secondary_span_m)
    d6, d7, d8 = (t.bogie_to_wheelset_height_m, t.secondary_to_bogie_height_m,
                  t.carbody_to_secondary_height_m)
    expected = {
        (("carbody", "Z"), ("carbody", "Z")): 4 * ksv,
        (("carbody", "pitch"), ("carbody", "pitch")): 4 * ksv * d2**2,
        (("carbody", "roll"), ("carbody", "roll")): 4 * ksv * d5**2 + 4 * ksh * d8**2,
        (("carbody", "Y"), ("carbody", "Y")): 4 * ksh,
        (("bogie1", "Z"), ("bogie1", "Z")): 2 * ksv + 4 * kpv,
        (("bogie1", "pitch"), ("bogie1", "pitch")): 4 * kpv * d1**2,
        (("bogie1", "roll"), ("bogie1", "roll")): (2 * ksv * d5**2 + 4 * kpv * d4**2
                                                   + 2 * ksh * d7**2 + 4 * kph * d6**2),
        (("carbody", "Z"), ("bogie1", "Z")): -2 * ksv,
        (("carbody", "pitch"), ("bogie1", "Z")): 2 * ksv * d2,  # z = Z - x beta, bogie 1 ahead
        # springs d8 below the centre: u_y = Y - d8 phi (roll right side down)
        (("carbody", "Y"), ("carbody", "roll")): -4 * ksh * d8,
        (("wheelset1", "Y"), ("wheelset1", "Y")): 2 * kph,
    }
    for (a, b), value in expected.items():
        assert entry(car, a, b) == pytest.approx(value, rel=1e-12), f"K[{a}, {b}]"


def test_matrices_symmetric_with_two_rigid_body_modes(car):
    m, c, k = car.matrices
    np.testing.assert_allclose(k, k.T, atol=1e-6, err_msg="stiffness symmetric")
    eig = np.linalg.eigvalsh(k)
    assert np.sum(eig < 1e-6 * eig.max()) == 2, (
        "free lateral translation and yaw of the whole car (only creep damping holds them)")
    assert np.all(np.diag(m) > 0), "positive masses"


def test_rigid_rail_translation_gives_no_contact_force(car):
    # a uniform rail offset moves the whole car rigidly: no suspension force, Lambda = 0
    k_ip, _, _ = car.input_matrices
    m, _, k = car.matrices
    u = np.tile([1e-3, 0.0], 4)
    x = np.linalg.lstsq(k, -k_ip @ u, rcond=None)[0]
    cm = car.contact_matrices
    lam = cm["k_pi"] @ x + cm["k_pp"] @ u
    np.testing.assert_allclose(lam, 0.0, atol=1e-6, err_msg="static rail offset, no force")


def test_static_wheel_loads_sum_to_the_train_weight():
    cfg = Car31Train(n_cars=3, carbody_mass_kg=(40000.0, 44000.0, 48000.0))
    train = Train31.from_config(cfg, V)
    weight = sum((mc + 2 * 3200.0 + 4 * 2400.0) * G for mc in (40000.0, 44000.0, 48000.0))
    assert 2 * train.static_wheel_loads_n.sum() == pytest.approx(weight, rel=1e-12), "weight"
    assert len({id(c) for c in train.cars}) == 3, "each car its own car-body mass"
    np.testing.assert_allclose(train.wheelset_offsets_m[:5], [0, 2.5, 17.36, 19.86, 25.0],
                               atol=1e-12, err_msg="wheelset layout (d1, d2, d3)")


def test_creep_coefficients_scale_with_load():
    params = CarParameters.from_config(Car31Train(), 40000.0)
    ref = CreepCoefficients.at_load(params, params.creep_reference_wheel_load_n)
    big = CreepCoefficients.at_load(params, 8 * params.creep_reference_wheel_load_n)
    assert ref.f11_n == pytest.approx(1.1e7) and ref.f33_n_m2 == pytest.approx(85.0), "ref"
    assert big.f11_n / ref.f11_n == pytest.approx(4.0), "f11 ~ N^(2/3)"
    assert big.f22_n / ref.f22_n == pytest.approx(4.0), "f22 ~ N^(2/3)"
    assert big.f23_n_m / ref.f23_n_m == pytest.approx(8.0), "f23 ~ N"
    assert big.f33_n_m2 / ref.f33_n_m2 == pytest.approx(16.0), "f33 ~ N^(4/3)"


def test_mass_matrix_diagonal_of_table_1():
    params = CarParameters.from_config(Car31Train(), 40000.0)
    diag = np.diag(mass_matrix(params))
    assert diag[DOFS.index(("carbody", "pitch"))] == 1.84e6, "Table 1's J_cx read as pitch"
    assert diag[DOFS.index(("carbody", "roll"))] == 5.06e5, "Table 1's J_cy read as roll"
    assert diag[DOFS.index(("bogie2", "yaw"))] == 7300.0, "J_gz"
    assert diag[DOFS.index(("wheelset4", "Z"))] == 2400.0, "M_w"


@pytest.mark.parametrize("kmh", [300, 340, 380])
def test_paper_creep_formulation_is_stable(kmh):
    params = CarParameters.from_config(Car31Train(), 40000.0)
    assert check_stability(params, kmh / 3.6) <= 1e-6, f"paper eq. 5 stable at {kmh} km/h"


def test_standard_creepages_hunt_below_300_kmh_with_table_1():
    params = CarParameters.from_config(Car31Train(), 40000.0)
    with pytest.raises(VehicleInstabilityError, match="unstable"):
        check_stability(params, 300 / 3.6, conicity=0.15, yaw_coupling=True)
    v_crit = critical_speed_m_s(params, conicity=0.15)
    assert v_crit is not None and v_crit * 3.6 < 300, f"critical speed {v_crit} m/s"
