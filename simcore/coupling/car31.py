r"""The car31 train as a :class:`~simcore.coupling.vehicle.CoupledVehicle`, and its two solvers.

Iterative: :class:`Car31Vehicle` in the staggered coupling of :mod:`simcore.coupling.staggered`
(paper 2.4). The cars are linear and time invariant between iterations and are integrated
whole by :func:`simcore.newmark.newmark_lti`: their response to the irregularity once (the
rigid state), then only the bridge-induced part from the time the first wheelset reaches the
bridge, superposed. A wheelset's bridge loads are (paper eq. 7) the vertical
:math:`P_L + P_R`, the lateral :math:`H_L + H_R` and the torque :math:`b_0 (P_R - P_L)` about
the track centre line.

Coupled: :class:`Car31Vehicle` in :func:`simcore.coupling.monolithic.solve_monolithic`. Each
car's 16 input channels are the bounce (:math:`w + e\theta`) and roll (:math:`\theta`) of its
four wheelsets, :math:`u_p`, and the lateral rail motion :math:`v + h\theta` under its eight
wheels, :math:`y_r`; with the car equation of :mod:`simcore.vehicle.car31`,
:math:`M\ddot x + C\dot x + Kx = -K_{ip}u_p - C_{ip}\dot u_p + B\dot y_r`, the contact loads
:math:`\Lambda = M_{pp}\ddot u_p + C_{pi}\dot x + K_{pi}x + C_{pp}\dot u_p + K_{pp}u_p` and
the lateral forces on the rails :math:`H = -(L_v\dot x + L_r\dot y_r)`, the monolithic
matrices are :math:`K_{xu} = [K_{ip}\ 0]`, :math:`C_{xu} = [C_{ip}\ -B]`,
:math:`M_{uu} = \mathrm{diag}(M_{pp}, 0)`, :math:`C_{uu} = \mathrm{diag}(C_{pp}, L_r)`,
:math:`K_{uu} = \mathrm{diag}(K_{pp}, 0)`, :math:`C_{ux} = [C_{pi}; L_v]`,
:math:`K_{ux} = [K_{pi}; 0]`, static loads :math:`2 P_0` on bounce.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.linalg

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import RailMotion, WheelPaths
from simcore.coupling.car31_output import car31_info, vehicle_output
from simcore.coupling.car31_system import (
    CarResponse,
    PassageSetup,
    RailInputs,
    bridge_inputs,
    car_outputs,
    car_response,
    irregularity_inputs,
    point_forces,
    prepare_passage,
)
from simcore.coupling.common import PassageContext
from simcore.coupling.monolithic import solve_monolithic
from simcore.coupling.staggered import solve_staggered
from simcore.coupling.vehicle import LATERAL, ROLL, VERTICAL, ContactLoads, InputMatrices
from simcore.result import PassageResult, VehicleOutput
from simcore.vehicle.car31 import INDEPENDENT
from simcore.vehicle.train import WHEELSETS_PER_CAR

N_IN = 2 * WHEELSETS_PER_CAR  #: bounce and roll inputs per car (as many lateral ones)
N_DOFS = len(INDEPENDENT)  #: independent DOFs per car (23)


@dataclass(frozen=True)
class Car31Vehicle:
    """The car31 train over its time layout (:func:`prepare_passage`); the state is the
    :class:`CarResponse` of every car on its own window."""

    setup: PassageSetup
    name: str = field(default="car31", init=False)
    interacts: bool = field(default=True, init=False)

    @property
    def config(self) -> PassageConfig:
        """The passage's configuration."""
        return self.setup.context.config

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
        return car31_info(self.setup)

    @cached_property
    def _irregularity(self) -> RailInputs:
        """Irregularity inputs of a car on its window (shared by every car)."""
        s = self.setup
        return irregularity_inputs(self.config, s.layout, s.track)

    def _response(self, inputs: RailInputs) -> CarResponse:
        sc = self.config.solver
        return car_response(self.setup.train, inputs, sc.dt_s, sc.newmark_beta,
                            sc.newmark_gamma)

    def rigid_state(self) -> CarResponse:
        """The cars on the irregular track and a rigid bridge."""
        return self._response(self._irregularity)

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

    def output(self, state: CarResponse) -> VehicleOutput:
        """:func:`~simcore.coupling.car31_output.vehicle_output` of ``state``."""
        return vehicle_output(self.setup, state)


    # the monolithic solver's view: per car 23 DOFs x, inputs u (bounce, roll of wheelsets 1-4)
    # and y (lateral rail, left and right of wheelsets 1-4), 16 channels

    @property
    def n_dofs(self) -> int:
        """23 independent DOFs per car."""
        return self.setup.train.n_cars * N_DOFS

    @property
    def first_step(self) -> int:
        """Where the first car's window begins (its approach)."""
        return int(self.setup.layout.car_start_step.min())

    @property
    def dof_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Block-diagonal (M, C, K) of the cars (:attr:`Car31.matrices`)."""
        cars = self.setup.train.cars
        return tuple(scipy.linalg.block_diag(*(car.matrices[i] for car in cars))
                     for i in range(3))

    @property
    def input_channels(self) -> tuple[np.ndarray, np.ndarray]:
        """Channels of car k at 16 k ... 16 k + 15: z1, phi1, ..., z4, phi4, yL1, yR1, ..."""
        j = np.arange(WHEELSETS_PER_CAR).repeat(2)
        per_car = np.concatenate([j, j])
        kinds = np.concatenate([np.tile([VERTICAL, ROLL], WHEELSETS_PER_CAR),
                                np.full(N_IN, LATERAL)])
        n = self.setup.train.n_cars
        contact = (per_car[None, :] + WHEELSETS_PER_CAR * np.arange(n)[:, None]).ravel()
        return contact, np.tile(kinds, n)

    @cached_property
    def input_matrices(self) -> InputMatrices:
        r"""From :attr:`Car31.input_matrices`, :attr:`Car31.contact_matrices` and
        :attr:`Car31.lateral_force_matrices`: the bounce and roll loads are the contact loads
        :math:`\Lambda` (static :math:`2 P_0` on bounce), the lateral ones the creep forces
        :math:`H = -(L_v \dot x + L_r \dot y)`."""
        parts: dict[str, list[np.ndarray]] = {key: [] for key in (
            "kxu", "cxu", "muu", "cuu", "kuu", "cux", "kux")}
        zero_xu, zero_uu = np.zeros((N_DOFS, N_IN)), np.zeros((N_IN, N_IN))
        for car in self.setup.train.cars:
            k_ip, c_ip, b_i = car.input_matrices
            cm = car.contact_matrices
            lat_v, lat_r = car.lateral_force_matrices
            parts["kxu"].append(np.hstack([k_ip, zero_xu]))
            parts["cxu"].append(np.hstack([c_ip, -b_i]))
            parts["muu"].append(scipy.linalg.block_diag(cm["m_pp"], zero_uu))
            parts["cuu"].append(scipy.linalg.block_diag(cm["c_pp"], lat_r))
            parts["kuu"].append(scipy.linalg.block_diag(cm["k_pp"], zero_uu))
            parts["cux"].append(np.vstack([cm["c_pi"], lat_v]))
            parts["kux"].append(np.vstack([cm["k_pi"], np.zeros((N_IN, N_DOFS))]))
        static = np.zeros((self.setup.train.n_cars, 2 * N_IN))
        static[:, 0:N_IN:2] = 2.0 * self.setup.train.static_wheel_loads_n.reshape(
            -1, WHEELSETS_PER_CAR)
        return InputMatrices(**{key: scipy.linalg.block_diag(*mats)
                                for key, mats in parts.items()}, static=static.ravel())

    def irregularity_inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every car's irregularity inputs on the global steps of its window."""
        layout, irr, n_cars = self.setup.layout, self._irregularity, self.setup.train.n_cars
        n_total = layout.n_steps - self.first_step
        r, r_d, r_dd = (np.zeros((n_total, n_cars * 2 * N_IN)) for _ in range(3))
        for kc in range(n_cars):
            g0 = int(layout.car_start_step[kc]) - self.first_step
            rows = slice(g0, min(g0 + layout.n_local, n_total))
            n = rows.stop - rows.start
            u, y = slice(2 * N_IN * kc, 2 * N_IN * kc + N_IN), slice(
                2 * N_IN * kc + N_IN, 2 * N_IN * (kc + 1))
            r[rows, u] = irr.u[:n, 0]
            r_d[rows, u] = irr.u_dot[:n, 0]
            r_d[rows, y] = irr.y_dot[:n, 0]
            r_dd[rows, u] = irr.u_ddot[:n, 0]
        return r, r_d, r_dd

    def coupled_state(self, x: np.ndarray, x_dot: np.ndarray, x_ddot: np.ndarray,
                      rail: RailMotion) -> CarResponse:
        """Wheel forces and floor accelerations from the coupled car states (the output
        equations of the iterative path, :func:`car_outputs`)."""
        s = self.setup
        layout, irr = s.layout, self._irregularity
        moved = bridge_inputs(rail, s.paths, layout, s.train.n_cars)
        w0, n = layout.window_start, layout.n_local
        parts = [np.zeros((n, s.train.n_cars, WHEELSETS_PER_CAR)) for _ in range(5)]
        for kc, car in enumerate(s.train.cars):
            inputs = []
            for a, b in zip((irr.u, irr.u_dot, irr.u_ddot, irr.y_dot),
                            (moved.u, moved.u_dot, moved.u_ddot, moved.y_dot), strict=True):
                total = a[:, 0].copy()
                total[w0:] += b[:, kc]
                inputs.append(total)
            g0 = int(layout.car_start_step[kc]) - self.first_step
            cols = slice(kc * N_DOFS, (kc + 1) * N_DOFS)
            states = (st[g0:g0 + n, cols] for st in (x, x_dot, x_ddot))
            values = car_outputs(car, *(a.T for a in (*inputs, *states)))
            for part, value in zip(parts, values, strict=True):
                part[:, kc] = value.T
        return CarResponse(*parts)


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
    context = PassageContext.build(config, bridge)
    vehicle = Car31Vehicle(prepare_passage(context, stiffness_factor))
    return solve_staggered(context, vehicle, relaxation=relaxation)


def solve_car31_coupled(config: PassageConfig, *, bridge: BridgeModel | None = None
                        ) -> PassageResult:
    """Monolithic solution of the car31 passage
    (:func:`simcore.coupling.monolithic.solve_monolithic`; no iteration: ``iterations = 1``).

    Raises
    ------
    VehicleInstabilityError
        If the linear car is unstable at the speed.
    """
    context = PassageContext.build(config, bridge)
    return solve_monolithic(context, Car31Vehicle(prepare_passage(context)))


def solve_car31(config: PassageConfig) -> PassageResult:
    """The car31 passage with the configured ``solver.method`` (iterative or coupled)."""
    if config.solver.method == "coupled":
        return solve_car31_coupled(config)
    return solve_car31_iterative(config)
