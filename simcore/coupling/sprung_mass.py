r"""Sprung mass crossing the bridge (``train.model = "sprung_mass"``), two ways.

*Iterative* (paper 2.4): :class:`SprungMassVehicle` in the staggered coupling of
:mod:`simcore.coupling.staggered` (vehicle on the rigid rail, bridge under the contact force,
vehicle on the moved bridge, ... until the contact force changes by less than
``solver.tolerance`` times its dynamic part :math:`\max_t |P - m g|` while on the bridge).

*Coupled*: one Newmark system for the generalised bridge coordinates :math:`q` and the mass
displacement :math:`z`, with the contact-point shape :math:`\phi = \phi_w + e \phi_\theta`
and its slope :math:`\phi'` at :math:`x(t) = V t`:

.. math::

    \begin{bmatrix} M_b & 0 \\ 0 & m \end{bmatrix} \ddot x
    + \begin{bmatrix} C_b + c \phi \phi^T & -c \phi \\ -c \phi^T & c \end{bmatrix} \dot x
    + \begin{bmatrix} K_b + k \phi \phi^T + c V \phi \phi'^T & -k \phi \\
                      -k \phi^T - c V \phi'^T & k \end{bmatrix} x
    = \begin{bmatrix} m g \phi \\ 0 \end{bmatrix}

Both discretise the same equations at the same time points, so at convergence they agree to
the iteration tolerance.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import (
    BridgeBasis,
    RailMotion,
    WheelPaths,
    select_basis,
    wheel_paths,
)
from simcore.coupling.common import bridge_result, default_tail_s, passage_time_s
from simcore.coupling.staggered import solve_staggered
from simcore.coupling.vehicle import ContactLoads
from simcore.newmark import NewmarkResult, NewmarkStepper, newmark_modal
from simcore.result import PassageResult
from simcore.vehicle.sprung_mass import SprungMass


@dataclass(frozen=True)
class SprungMassVehicle:
    """The sprung mass as a :class:`~simcore.coupling.vehicle.RailVehicle`: one contact
    entering the bridge at ``t = 0`` on a smooth rail.

    The state is the contact force on the grid, ``(n_steps, 1)`` [N]; on the rigid bridge it is
    the weight m g.
    """

    config: PassageConfig
    mass: SprungMass
    time_s: np.ndarray  #: (n_steps,) [s]
    paths: WheelPaths
    name: str = field(default="sprung_mass", init=False)
    interacts: bool = field(default=True, init=False)

    @classmethod
    def build(cls, config: PassageConfig, basis: BridgeBasis) -> SprungMassVehicle:
        """Time grid (until one first-vertical period after the mass left) and contact path."""
        t = passage_time_s(basis.bridge.length_m, config.speed_m_s, 0.0, config.solver.dt_s,
                           tail_s=default_tail_s(basis))
        paths = wheel_paths(basis, config.speed_m_s * t[:, None])
        return cls(config, SprungMass.from_config(config.train), t, paths)

    @property
    def static_loads_n(self) -> np.ndarray:
        """The weight m g [N], ``(1,)``."""
        return np.array([self.mass.weight_n])

    @property
    def half_gauge_m(self) -> float:
        """Half the track gauge [m] (the lever of the torsional residual's floor)."""
        return 0.5 * self.config.train.track_gauge_m

    @property
    def solver_info(self) -> dict[str, object]:
        """No model metadata."""
        return {}

    def rigid_state(self) -> np.ndarray:
        """Contact force on the rigid, smooth rail: the weight [N]."""
        return np.full(self.paths.on.shape, self.mass.weight_n)

    def moved_state(self, rigid: np.ndarray, rail: RailMotion) -> np.ndarray:
        """Contact force with the mass driven by the rail motion from rest (``rigid`` is the
        static weight, which :meth:`SprungMass.contact_force_n` includes)."""
        sol, m = self.config.solver, self.mass
        r, r_d = self.paths.grid(rail.vertical_m), self.paths.grid(rail.vertical_velocity_m_s)
        car = newmark_modal(np.array([m.omega_rad_s]), np.array([m.damping_ratio]),
                            m.base_excitation(r, r_d), sol.dt_s, beta=sol.newmark_beta,
                            gamma=sol.newmark_gamma)
        return m.contact_force_n(car.displacement, car.velocity, r, r_d)

    def loads(self, state: np.ndarray) -> ContactLoads:
        """Vertical contact force at the on-bridge points."""
        return ContactLoads(state.reshape(-1)[self.paths.flat_index])

    def complete(self, result: PassageResult, state: np.ndarray) -> None:
        """Vehicle acceleration and smallest contact force (:func:`_vehicle_indices`)."""
        result.vehicle_indices.update(_vehicle_indices(self.mass, state[:, 0],
                                                       self.paths.on[:, 0]))


def _basis(config: PassageConfig, bridge: BridgeModel | None) -> BridgeBasis:
    return select_basis(bridge or BridgeModel(config.bridge), config.solver.n_modes)


def solve_sprung_mass(config: PassageConfig, *, bridge: BridgeModel | None = None
                      ) -> PassageResult:
    """Dispatch on ``config.solver.method`` (``"iterative"`` or ``"coupled"``)."""
    if config.solver.method == "coupled":
        return solve_sprung_mass_coupled(config, bridge=bridge)
    return solve_sprung_mass_iterative(config, bridge=bridge)


def solve_sprung_mass_iterative(config: PassageConfig, *, bridge: BridgeModel | None = None
                                ) -> PassageResult:
    """Staggered iteration (:func:`simcore.coupling.staggered.solve_staggered`).

    Raises
    ------
    ConvergenceError
        If ``solver.max_iterations`` bridge runs do not reach ``solver.tolerance``.
    """
    start = time.perf_counter()
    basis = _basis(config, bridge)
    return solve_staggered(config, basis, SprungMassVehicle.build(config, basis),
                           start_s=start)


def _vehicle_indices(vehicle: SprungMass, contact_n: np.ndarray, on: np.ndarray
                     ) -> dict[str, float]:
    """Largest vertical acceleration of the mass, :math:`|P - m g| / m` [m/s^2], and smallest
    contact force [N], while the contact point is on the bridge."""
    if not on.any():
        return {}
    p = contact_n[on]
    return {"max_vehicle_acceleration_m_s2": float(np.abs(p - vehicle.weight_n).max()
                                                   / vehicle.mass_kg),
            "min_wheel_load_n": float(p.min())}


def solve_sprung_mass_coupled(config: PassageConfig, *, bridge: BridgeModel | None = None
                              ) -> PassageResult:
    """Monolithic Newmark solution of bridge and sprung mass with time-varying coupling."""
    start = time.perf_counter()
    basis = _basis(config, bridge)
    model = SprungMassVehicle.build(config, basis)
    paths, t, vehicle = model.paths, model.time_s, model.mass
    sol, e, v = config.solver, config.bridge.track_eccentricity_m, config.speed_m_s
    n_steps, nb = t.size, basis.size
    w_x, _, theta_x = paths.slopes
    phi = np.zeros((n_steps, nb))
    dphi = np.zeros((n_steps, nb))
    phi[paths.step_index] = paths.shapes.w + e * paths.shapes.theta
    dphi[paths.step_index] = w_x + e * theta_x
    mb, cb, kb = basis.matrices()
    m_, c_, k_ = vehicle.mass_kg, vehicle.damping_n_s_m, vehicle.stiffness_n_m
    mass = np.zeros((nb + 1, nb + 1))
    mass[:nb, :nb] = mb
    mass[nb, nb] = m_
    outer = phi[:, :, None] * phi[:, None, :]
    damping = np.zeros((n_steps, nb + 1, nb + 1))
    damping[:, :nb, :nb] = cb + c_ * outer
    damping[:, :nb, nb] = damping[:, nb, :nb] = -c_ * phi
    damping[:, nb, nb] = c_
    stiffness = np.zeros_like(damping)
    stiffness[:, :nb, :nb] = kb + k_ * outer + c_ * v * phi[:, :, None] * dphi[:, None, :]
    stiffness[:, :nb, nb] = -k_ * phi
    stiffness[:, nb, :nb] = -k_ * phi - c_ * v * dphi
    stiffness[:, nb, nb] = k_
    force = np.zeros((n_steps, nb + 1))
    force[:, :nb] = vehicle.weight_n * phi
    stepper = NewmarkStepper(sol.dt_s, beta=sol.newmark_beta, gamma=sol.newmark_gamma)
    zero = np.zeros(nb + 1)
    x, xd, xdd = stepper.run_varying(mass, damping, stiffness, force, zero, zero)
    bridge_response = NewmarkResult(x[:, :nb], xd[:, :nb], xdd[:, :nb], sol.dt_s,
                                    sol.newmark_beta, sol.newmark_gamma, "coupled-step")
    rail = (phi * x[:, :nb]).sum(axis=1)
    rail_velocity = (phi * xd[:, :nb]).sum(axis=1) + v * (dphi * x[:, :nb]).sum(axis=1)
    contact = vehicle.contact_force_n(x[:, nb], xd[:, nb], rail, rail_velocity)
    result = bridge_result(config, basis, bridge_response, t, converged=True, iterations=1,
                           wall_time_s=time.perf_counter() - start,
                           wheel_forces_n=np.where(paths.on[:, 0], contact, 0.0)[:, None],
                           solver_info={"method": "coupled"})
    result.vehicle_indices.update(_vehicle_indices(vehicle, contact, paths.on[:, 0]))
    return result
