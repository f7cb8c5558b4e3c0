r"""Sprung mass crossing the bridge (``train.model = "sprung_mass"``), two ways.

*Iterative* (paper 2.4): :class:`SprungMassVehicle` in the staggered coupling of
:mod:`simcore.coupling.staggered` (vehicle on the rigid rail, bridge under the contact force,
vehicle on the moved bridge, ... until the contact force changes by less than
``solver.tolerance`` times its dynamic part :math:`\max_t |P - m g|` while on the bridge).

*Coupled*: :class:`SprungMassVehicle` in the monolithic solver of
:mod:`simcore.coupling.monolithic`, one Newmark system for the generalised bridge coordinates
:math:`q` and the mass displacement :math:`z`, with the contact-point shape
:math:`\phi = \phi_w + e \phi_\theta` and its slope :math:`\phi'` at :math:`x(t) = V t`:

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

from dataclasses import dataclass, field

import numpy as np

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import RailMotion, WheelPaths, wheel_paths
from simcore.coupling.common import PassageContext, default_tail_s, passage_time_s
from simcore.coupling.monolithic import solve_monolithic
from simcore.coupling.staggered import solve_staggered
from simcore.coupling.vehicle import VERTICAL, ContactLoads, InputMatrices
from simcore.newmark import newmark_modal
from simcore.result import PassageResult, VehicleOutput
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
    def build(cls, context: PassageContext) -> SprungMassVehicle:
        """Time grid (until one first-vertical period after the mass left) and contact path."""
        config, basis = context.config, context.basis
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

    def output(self, state: np.ndarray) -> VehicleOutput:
        """Vehicle acceleration and smallest contact force (:func:`_vehicle_indices`)."""
        return VehicleOutput(_vehicle_indices(self.mass, state[:, 0], self.paths.on[:, 0]))

    # the monolithic solver's view: one DOF z, one vertical input channel r
    n_dofs: int = field(default=1, init=False)
    first_step: int = field(default=0, init=False)

    @property
    def dof_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(m, c, k) as 1 x 1 matrices."""
        m = self.mass
        return (np.array([[m.mass_kg]]), np.array([[m.damping_n_s_m]]),
                np.array([[m.stiffness_n_m]]))

    @property
    def input_channels(self) -> tuple[np.ndarray, np.ndarray]:
        """The contact's vertical rail motion."""
        return np.array([0]), np.array([VERTICAL])

    @property
    def input_matrices(self) -> InputMatrices:
        """m z'' + c z' + k z = k r + c r', P = m g - (k r + c r' - k z - c z')."""
        k, c = np.array([[self.mass.stiffness_n_m]]), np.array([[self.mass.damping_n_s_m]])
        return InputMatrices(kxu=-k, cxu=-c, muu=np.zeros((1, 1)), cuu=c, kuu=k, cux=-c,
                             kux=-k, static=np.array([self.mass.weight_n]))

    def irregularity_inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """None: the rail is smooth."""
        zero = np.zeros((self.time_s.size, 1))
        return zero, zero, zero

    def coupled_state(self, x: np.ndarray, x_dot: np.ndarray, x_ddot: np.ndarray,
                      rail: RailMotion) -> np.ndarray:
        """Contact force from the mass's motion and the rail's under it."""
        r, r_d = self.paths.grid(rail.vertical_m), self.paths.grid(rail.vertical_velocity_m_s)
        return self.mass.contact_force_n(x, x_dot, r, r_d)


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
    context = PassageContext.build(config, bridge)
    return solve_staggered(context, SprungMassVehicle.build(context))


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
    """Monolithic Newmark solution of bridge and sprung mass with time-varying coupling
    (:func:`simcore.coupling.monolithic.solve_monolithic`)."""
    context = PassageContext.build(config, bridge)
    return solve_monolithic(context, SprungMassVehicle.build(context))
