"""Constant axle loads moving over the bridge (``train.model = "moving_force"``).

:class:`MovingForces` is the :class:`~simcore.coupling.vehicle.RailVehicle` whose loads do not
depend on the rail motion: the staggered coupling makes one bridge run.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import RailMotion, WheelPaths, wheel_paths
from simcore.coupling.common import PassageContext, default_tail_s, passage_time_s
from simcore.coupling.staggered import solve_staggered
from simcore.coupling.vehicle import ContactLoads
from simcore.result import PassageResult, VehicleOutput
from simcore.vehicle.axles import axle_layout


@dataclass(frozen=True)
class MovingForces:
    """The train's static axle loads at constant speed; the first axle enters at ``t = 0``.

    The state is the ``(n_axles,)`` array of axle loads [N].
    """

    time_s: np.ndarray  #: (n_steps,) [s]
    paths: WheelPaths
    static_loads_n: np.ndarray  #: (n_axles,) [N]
    half_gauge_m: float
    name: str = field(default="moving_force", init=False)
    interacts: bool = field(default=False, init=False)

    @classmethod
    def build(cls, context: PassageContext) -> MovingForces:
        """Axle layout, time grid (until one first-vertical period after the last axle left)
        and axle paths of ``context.config.train``."""
        config, basis = context.config, context.basis
        positions, loads = axle_layout(config.train)
        speed = config.speed_m_s
        t = passage_time_s(basis.bridge.length_m, speed, float(positions[-1]), config.solver.dt_s,
                           tail_s=default_tail_s(basis))
        paths = wheel_paths(basis, speed * t[:, None] - positions[None, :])
        return cls(t, paths, loads, 0.5 * config.train.track_gauge_m)

    @property
    def solver_info(self) -> dict[str, object]:
        """No model metadata."""
        return {}

    def rigid_state(self) -> np.ndarray:
        """The axle loads [N]."""
        return self.static_loads_n

    def moved_state(self, rigid: np.ndarray, rail: RailMotion) -> np.ndarray:
        """The axle loads again: they do not feel the rail."""
        return rigid

    def loads(self, state: np.ndarray) -> ContactLoads:
        """Vertical axle loads at the on-bridge points."""
        return ContactLoads(state[self.paths.wheel_index])

    def output(self, state: np.ndarray) -> VehicleOutput:
        """Nothing to add: moving forces have no vehicle indices."""
        return VehicleOutput()


def solve_moving_force(config: PassageConfig, *, bridge: BridgeModel | None = None
                       ) -> PassageResult:
    """Bridge response to the train's static axle loads at constant speed.

    The loads act on the track at ``bridge.track_eccentricity_m``. No iteration is needed:
    ``converged`` is true and ``iterations`` is 1.
    """
    context = PassageContext.build(config, bridge)
    return solve_staggered(context, MovingForces.build(context))
