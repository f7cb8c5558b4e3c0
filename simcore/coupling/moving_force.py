"""Constant axle loads moving over the bridge (``train.model = "moving_force"``)."""

from __future__ import annotations

import time

import numpy as np

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import (
    generalized_force,
    integrate_bridge,
    select_basis,
    wheel_paths,
)
from simcore.coupling.common import bridge_result, default_tail_s, passage_time_s
from simcore.result import PassageResult
from simcore.train_loads import axle_layout


def solve_moving_force(config: PassageConfig, *, bridge: BridgeModel | None = None
                       ) -> PassageResult:
    """Bridge response to the train's static axle loads at constant speed.

    The first axle enters the bridge at ``t = 0``; the loads act on the track at
    ``bridge.track_eccentricity_m``. No iteration is needed: ``converged`` is true and
    ``iterations`` is 1.
    """
    start = time.perf_counter()
    bridge = bridge or BridgeModel(config.bridge)
    basis = select_basis(bridge, config.solver.n_modes)
    positions, loads = axle_layout(config.train)
    speed, dt = config.speed_m_s, config.solver.dt_s
    t = passage_time_s(bridge.length_m, speed, float(positions[-1]), dt,
                       tail_s=default_tail_s(basis))
    paths = wheel_paths(basis, speed * t[:, None] - positions[None, :])
    axle_forces = np.broadcast_to(loads, paths.on.shape)
    force = generalized_force(basis, paths, axle_forces,
                              eccentricity_m=config.bridge.track_eccentricity_m)
    response = integrate_bridge(basis, force, dt, beta=config.solver.newmark_beta,
                                gamma=config.solver.newmark_gamma)
    return bridge_result(config, basis, response, t, converged=True, iterations=1,
                         wall_time_s=time.perf_counter() - start,
                         wheel_forces_n=np.where(paths.on, axle_forces, 0.0))
