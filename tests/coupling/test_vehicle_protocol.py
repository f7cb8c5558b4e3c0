"""The vehicle interface of the coupling (simcore.coupling.vehicle, staggered, monolithic):
load components, relaxation and the residual against hand values, and the loops reused by a
vehicle written here."""

from dataclasses import FrozenInstanceError, dataclass, field

import numpy as np
import pytest

from simcore.config import PassageConfig
from simcore.coupling.bridge_response import WheelPaths
from simcore.coupling.common import PassageContext
from simcore.coupling.moving_force import MovingForces, solve_moving_force
from simcore.coupling.staggered import DYNAMIC_FORCE_FLOOR, load_change, solve_staggered
from simcore.coupling.vehicle import ContactLoads


def test_components_are_paper_eq_7():
    loads = ContactLoads(np.array([100.0, 50.0]), np.array([3.0, -2.0]), np.array([7.0, 0.0]))
    e, h = 2.5, 0.4
    expected = np.array([[3.0, -2.0], [100.0, 50.0],
                         [2.5 * 100 + 7.0 + 0.4 * 3.0, 2.5 * 50 + 0.0 - 0.4 * 2.0]])
    np.testing.assert_allclose(loads.components(e, h), expected, rtol=1e-15,
                               err_msg="lateral, vertical, e Fz + T + h Fy")
    only_vertical = ContactLoads(np.array([10.0]))
    np.testing.assert_array_equal(only_vertical.components(e, h), [[0.0], [10.0], [25.0]],
                                  err_msg="missing loads are zero")


def test_relaxation_mixes_every_load_and_treats_missing_ones_as_zero():
    new = ContactLoads(np.array([10.0]), np.array([4.0]), None)
    old = ContactLoads(np.array([20.0]), None, None)
    mixed = new.relaxed(old, 0.25)
    assert mixed.vertical_n[0] == pytest.approx(0.25 * 10 + 0.75 * 20, rel=1e-15)
    assert mixed.lateral_n is not None and mixed.lateral_n[0] == pytest.approx(1.0, rel=1e-15)
    assert mixed.torque_n_m is None, "zero in both stays None"


def _paths(wheel_index: np.ndarray) -> WheelPaths:
    """Paths of which the residual reads only the contact of every point."""
    n = wheel_index.size
    return WheelPaths(basis=None, x_m=np.zeros((n, 2)), on=np.ones((n, 2), bool),
                      step_index=np.arange(n), wheel_index=wheel_index, shapes=None)


def test_residual_by_hand():
    """Two contacts, static 1000 N each, e = 0, half gauge 0.75 m; contact 0 changes by 2 N
    with a 40 N dynamic part (0.05), contact 1 by 0.1 N with a dynamic part below the floor
    of 1 N (0.1 / 1 = 0.1): r = 0.1."""
    wheel = np.array([0, 0, 1, 1])
    static = np.array([1000.0, 1000.0])
    old = ContactLoads(np.array([1000.0, 1038.0, 1000.0, 1000.2])).components(0.0, 0.0)
    new = ContactLoads(np.array([1000.0, 1040.0, 1000.0, 1000.3])).components(0.0, 0.0)
    r = load_change(new, old, _paths(wheel), static, 0.75, 0.0)
    floor = DYNAMIC_FORCE_FLOOR * 1000.0
    assert floor == 1.0
    assert r == pytest.approx(max(2.0 / 40.0, 0.1 / floor), rel=1e-9)


@dataclass(frozen=True)
class _FeelingForces(MovingForces):
    """Moving forces that claim to interact: the loop must iterate once more and find that
    nothing changed."""

    interacts: bool = field(default=True, init=False)


def test_the_staggered_loop_runs_any_vehicle():
    config = PassageConfig.model_validate({"train": {"model": "moving_force", "n_cars": 2}})
    context = PassageContext.build(config)
    base = MovingForces.build(context)
    vehicle = _FeelingForces(base.time_s, base.paths, base.static_loads_n, base.half_gauge_m)
    iterated = solve_staggered(context, vehicle)
    plain = solve_moving_force(config)
    assert plain.iterations == 1 and plain.residuals == (), "moving forces: one bridge run"
    assert iterated.iterations == 2 and iterated.residuals == (0.0,), (
        f"{iterated.iterations} runs, residuals {iterated.residuals}")
    np.testing.assert_array_equal(iterated.midspan_displacement_m, plain.midspan_displacement_m,
                                  err_msg="same loads, same bridge run")
    with pytest.raises(ValueError, match="relaxation"):
        solve_staggered(context, vehicle, relaxation=0.0)


def test_the_result_is_frozen():
    result = solve_moving_force(PassageConfig.model_validate({"train": {"model": "moving_force"}}))
    with pytest.raises(FrozenInstanceError):
        result.iterations = 2  # type: ignore[misc]
