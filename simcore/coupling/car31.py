r"""The car31 train as a :class:`~simcore.coupling.vehicle.RailVehicle`, and its two solvers.

Iterative: :class:`Car31Vehicle` in the staggered coupling of :mod:`simcore.coupling.staggered`
(paper 2.4). The cars are linear and time invariant between iterations and are integrated
whole by :func:`simcore.newmark.newmark_lti`: their response to the irregularity once (the
rigid state), then only the bridge-induced part from the time the first wheelset reaches the
bridge, superposed. A wheelset's bridge loads are (paper eq. 7) the vertical
:math:`P_L + P_R`, the lateral :math:`H_L + H_R` and the torque :math:`b_0 (P_R - P_L)` about
the track centre line. Coupled: :func:`simcore.coupling.car31_coupled.solve_car31_coupled`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import RailMotion, WheelPaths
from simcore.coupling.car31_coupled import solve_car31_coupled
from simcore.coupling.car31_output import car31_info, complete_result
from simcore.coupling.car31_system import (
    CarResponse,
    PassageSetup,
    RailInputs,
    bridge_inputs,
    car_response,
    global_forces,
    irregularity_inputs,
    point_forces,
    prepare_passage,
)
from simcore.coupling.staggered import solve_staggered
from simcore.coupling.vehicle import ContactLoads
from simcore.result import PassageResult


@dataclass(frozen=True)
class Car31Vehicle:
    """The car31 train over its time layout (:func:`prepare_passage`); the state is the
    :class:`CarResponse` of every car on its own window."""

    config: PassageConfig
    setup: PassageSetup
    name: str = field(default="car31", init=False)
    interacts: bool = field(default=True, init=False)

    @property
    def time_s(self) -> np.ndarray:
        """The global time grid [s]."""
        return self.setup.layout.time_s

    @property
    def paths(self) -> WheelPaths:
        """Paths of the wheelsets."""
        return self.setup.paths

    @property
    def static_loads_n(self) -> np.ndarray:
        """Static axle load 2 P0 of every wheelset [N]."""
        return 2.0 * self.setup.train.static_wheel_loads_n

    @property
    def half_gauge_m(self) -> float:
        """Half the track gauge b0 [m]."""
        return 0.5 * self.config.train.track_gauge_m

    @property
    def solver_info(self) -> dict[str, object]:
        """:func:`car31_info`."""
        return car31_info(self.config, self.setup.basis, self.setup.train)

    def _response(self, inputs: RailInputs) -> CarResponse:
        sc = self.config.solver
        return car_response(self.setup.train, inputs, sc.dt_s, sc.newmark_beta,
                            sc.newmark_gamma)

    def rigid_state(self) -> CarResponse:
        """The cars on the irregular track and a rigid bridge."""
        s = self.setup
        return self._response(irregularity_inputs(self.config, s.layout, s.track))

    def moved_state(self, rigid: CarResponse, rail: RailMotion) -> CarResponse:
        """``rigid`` plus the response to the bridge motion, integrated from the step the
        car's first wheelset reaches the bridge."""
        s = self.setup
        moved = bridge_inputs(rail, s.paths, s.layout, s.train.n_cars)
        return rigid + self._response(moved).shifted(s.layout.window_start, s.layout.n_local)

    def loads(self, state: CarResponse) -> ContactLoads:
        """Vertical, lateral and torsional (about the track centre) wheelset loads."""
        s = self.setup
        f = point_forces(state, s.layout, s.paths, s.train.static_wheel_loads_n)
        return ContactLoads(f.p_left + f.p_right, f.h_left + f.h_right,
                            self.half_gauge_m * (f.p_right - f.p_left))

    def complete(self, result: PassageResult, state: CarResponse) -> None:
        """:func:`complete_result` of ``state``."""
        s = self.setup
        forces = global_forces(state, s.layout, s.train.static_wheel_loads_n)
        complete_result(result, self.config, s.basis, s.layout, s.train, state, forces,
                        s.track)


def solve_car31_iterative(
    config: PassageConfig,
    *,
    bridge: BridgeModel | None = None,
    relaxation: float = 1.0,
    stiffness_factor: float = 1.0,
) -> PassageResult:
    r"""Iterative (staggered) solution of the car31 passage.

    Parameters
    ----------
    config : PassageConfig
    bridge : BridgeModel, optional
        A prebuilt bridge for ``config.bridge``.
    relaxation : float
        Under-relaxation :math:`\omega \in (0, 1]` of the wheel forces passed to the bridge.
    stiffness_factor : float
        Multiplies every suspension stiffness (verification: a stiff car tends to moving
        masses).

    Raises
    ------
    ValueError
        If ``relaxation`` is outside (0, 1].
    ConvergenceError
        If ``solver.max_iterations`` bridge runs do not reach ``solver.tolerance``.
    VehicleInstabilityError
        If the linear car is unstable at the speed.
    """
    start = time.perf_counter()
    setup = prepare_passage(config, bridge, stiffness_factor)
    return solve_staggered(config, setup.basis, Car31Vehicle(config, setup),
                           relaxation=relaxation, start_s=start)


def solve_car31(config: PassageConfig) -> PassageResult:
    """The car31 passage with the configured ``solver.method`` (iterative or coupled)."""
    if config.solver.method == "coupled":
        return solve_car31_coupled(config)
    return solve_car31_iterative(config)
