r"""What the train-bridge coupling needs of a vehicle model: :class:`RailVehicle`.

A *rail-driven linear vehicle* moves at constant speed over the passage's time grid; its
contact points (wheels, wheelsets, axles) follow known paths along the girder, and its loads on
the track are a linear (affine) function of the rail inputs at those points: the response to
the track irregularity on a rigid bridge (:meth:`RailVehicle.rigid_state`) plus, by
superposition, the response to the bridge motion under the contacts
(:meth:`RailVehicle.moved_state`). The staggered iteration
(:func:`simcore.coupling.staggered.solve_staggered`) works on this protocol alone; each model
gives what it adds to the result, its indices and histories (:meth:`RailVehicle.output`).

Implementations: :class:`simcore.coupling.moving_force.MovingForces` (constant axle loads, no
interaction), :class:`simcore.coupling.sprung_mass.SprungMassVehicle` and
:class:`simcore.coupling.car31.Car31Vehicle`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, TypeVar

import numpy as np

from simcore.coupling.bridge_response import (
    BridgeBasis,
    RailMotion,
    WheelPaths,
    generalized_force,
)
from simcore.result import VehicleOutput

State = TypeVar("State")


@dataclass(frozen=True)
class ContactLoads:
    """Loads of the vehicle's contacts on the track at the on-bridge points of its
    :class:`WheelPaths`, ``(n_on,)`` arrays (downward and along +v positive).

    ``torque_n_m`` is the torque about the track centre line (e.g. :math:`b_0 (P_R - P_L)` of
    a wheelset); the vertical load acts at the track eccentricity, the lateral one at the rail
    height. ``None`` stands for a load that is zero at every point.
    """

    vertical_n: np.ndarray  #: [N]
    lateral_n: np.ndarray | None = None  #: [N]
    torque_n_m: np.ndarray | None = None  #: [N m]

    def generalized_force(self, basis: BridgeBasis, paths: WheelPaths, *,
                          eccentricity_m: float, rail_height_m: float) -> np.ndarray:
        """Generalised bridge force of the loads, ``(n_steps, n_basis)``
        (:func:`simcore.coupling.bridge_response.generalized_force`)."""
        return generalized_force(basis, paths, self.vertical_n, self.lateral_n,
                                 self.torque_n_m, eccentricity_m=eccentricity_m,
                                 rail_height_m=rail_height_m)

    def components(self, eccentricity_m: float, rail_height_m: float) -> np.ndarray:
        r"""(lateral, vertical, torsional) bridge loads (paper eq. 7), ``(3, n_on)``.

        The torque about the girder axis is :math:`e F_z + T + h F_y` [N m].
        """
        fz = self.vertical_n
        fy = self.lateral_n if self.lateral_n is not None else np.zeros_like(fz)
        mt = eccentricity_m * fz
        if self.torque_n_m is not None:
            mt = mt + self.torque_n_m
        return np.stack([fy, fz, mt + rail_height_m * fy])

    def relaxed(self, previous: ContactLoads, omega: float) -> ContactLoads:
        r"""Under-relaxed loads :math:`\omega F + (1 - \omega) F_{previous}`."""
        def mix(a: np.ndarray | None, b: np.ndarray | None) -> np.ndarray | None:
            if a is None and b is None:
                return None
            zero = np.zeros_like(self.vertical_n)
            return (omega * (a if a is not None else zero)
                    + (1 - omega) * (b if b is not None else zero))
        return ContactLoads(omega * self.vertical_n + (1 - omega) * previous.vertical_n,
                            mix(self.lateral_n, previous.lateral_n),
                            mix(self.torque_n_m, previous.torque_n_m))


class RailVehicle(Protocol[State]):
    """A rail-driven linear vehicle, as the coupling sees it.

    ``State`` is whatever the model keeps of its response (contact forces, car responses);
    the coupling only passes it back to the model.
    """

    @property
    def name(self) -> str:
        """Model name, as in ``train.model``."""
        ...

    @property
    def time_s(self) -> np.ndarray:
        """The passage's time grid [s], ``(n_steps,)``; t = 0 when the first contact enters."""
        ...

    @property
    def paths(self) -> WheelPaths:
        """Where every contact is on the bridge at every step (basis values there)."""
        ...

    @property
    def static_loads_n(self) -> np.ndarray:
        """Static vertical load of every contact [N], ``(n_contacts,)``."""
        ...

    @property
    def half_gauge_m(self) -> float:
        """Lever of the torsional load's floor in the residual [m] (half the contact
        distance of a wheelset)."""
        ...

    @property
    def interacts(self) -> bool:
        """False when the loads do not depend on the rail motion (one bridge run)."""
        ...

    @property
    def solver_info(self) -> dict[str, object]:
        """Model metadata for ``PassageResult.solver_info``."""
        ...

    def rigid_state(self) -> State:
        """Response to the track irregularity on a rigid bridge."""
        ...

    def moved_state(self, rigid: State, rail: RailMotion) -> State:
        """Response on the moving bridge: ``rigid`` plus the response to the bridge motion
        ``rail`` at the on-bridge points of :attr:`paths`
        (:func:`~simcore.coupling.bridge_response.rail_motion`)."""
        ...

    def loads(self, state: State) -> ContactLoads:
        """Loads on the track at the on-bridge points of :attr:`paths`."""
        ...

    def output(self, state: State) -> VehicleOutput:
        """The model's indices and histories of ``state``, for the passage result."""
        ...


#: Channel kinds of :attr:`CoupledVehicle.input_channels`: the rail motion a channel reads.
VERTICAL, ROLL, LATERAL = 0, 1, 2


@dataclass(frozen=True)
class InputMatrices:
    r"""How the rail inputs :math:`u` (``n_u`` channels) drive the vehicle DOFs :math:`x`
    (``n_x``) and give its loads on the rail (:mod:`simcore.coupling.monolithic`):

    .. math::

        M \ddot x + C \dot x + K x = -(K_{xu} u + C_{xu} \dot u), \qquad
        L = S - (M_{uu} \ddot u + C_{uu} \dot u + K_{uu} u + C_{ux} \dot x + K_{ux} x).

    ``L`` is the load along each channel's rail motion (a vertical force for a vertical
    channel, a torque for a roll channel, a lateral force for a lateral one) [N or N m].
    """

    kxu: np.ndarray  #: (n_x, n_u)
    cxu: np.ndarray  #: (n_x, n_u)
    muu: np.ndarray  #: (n_u, n_u)
    cuu: np.ndarray  #: (n_u, n_u)
    kuu: np.ndarray  #: (n_u, n_u)
    cux: np.ndarray  #: (n_u, n_x)
    kux: np.ndarray  #: (n_u, n_x)
    static: np.ndarray  #: (n_u,) static loads S


class CoupledVehicle(RailVehicle[State], Protocol[State]):
    """A :class:`RailVehicle` that also gives its matrices, for the monolithic solver."""

    @property
    def n_dofs(self) -> int:
        """Number of independent vehicle DOFs ``n_x``."""
        ...

    @property
    def first_step(self) -> int:
        """Global step (<= 0) where the vehicle's integration starts, at rest."""
        ...

    @property
    def dof_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C, K) of the vehicle DOFs, ``(n_x, n_x)`` each."""
        ...

    @property
    def input_channels(self) -> tuple[np.ndarray, np.ndarray]:
        """(contact, kind) of every rail-input channel, ``(n_u,)`` int arrays; kinds are
        :data:`VERTICAL` (w + e theta), :data:`ROLL` (theta), :data:`LATERAL` (v + h theta)."""
        ...

    @property
    def input_matrices(self) -> InputMatrices:
        """The vehicle's input and load matrices."""
        ...

    def irregularity_inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Track-irregularity part of the inputs and its time derivatives on the global steps
        from :attr:`first_step` on, ``(n_steps - first_step, n_u)`` each (zero where a
        contact's window has not begun or is over)."""
        ...

    def coupled_state(self, x: np.ndarray, x_dot: np.ndarray, x_ddot: np.ndarray,
                      rail: RailMotion) -> State:
        """The state from the vehicle DOF histories ``(n_steps - first_step, n_x)`` and the
        bridge motion ``rail`` at the on-bridge points."""
        ...
