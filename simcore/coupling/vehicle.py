r"""What the train-bridge coupling needs of a vehicle model: :class:`RailVehicle`.

A *rail-driven linear vehicle* moves at constant speed over the passage's time grid; its
contact points (wheels, wheelsets, axles) follow known paths along the girder, and its loads on
the track are a linear (affine) function of the rail inputs at those points: the response to
the track irregularity on a rigid bridge (:meth:`RailVehicle.rigid_state`) plus, by
superposition, the response to the bridge motion under the contacts
(:meth:`RailVehicle.moved_state`). The staggered iteration
(:func:`simcore.coupling.staggered.solve_staggered`) works on this protocol alone; each model
adds its own indices to the result (:meth:`RailVehicle.complete`).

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
from simcore.result import PassageResult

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
        ``rail`` at the on-bridge points of :attr:`paths` (``rail_motion(...,
        at_points=True)``)."""
        ...

    def loads(self, state: State) -> ContactLoads:
        """Loads on the track at the on-bridge points of :attr:`paths`."""
        ...

    def complete(self, result: PassageResult, state: State) -> None:
        """Add the model's indices and histories of ``state`` to ``result``."""
        ...
