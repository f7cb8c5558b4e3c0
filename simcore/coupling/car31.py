r"""Staggered iteration of the car31 train-bridge system (paper 2.4).

1. The cars run over the irregular track on a rigid bridge; their wheel forces are recorded.
2. The bridge (modal Newmark recurrences) is solved under those forces (run 1).
3. The cars run again on the moved bridge (rail inputs = irregularity + bridge motion under the
   wheels), giving new wheel forces; the bridge is solved again (run 2), and so on.
4. The iteration stops when, for every wheelset and each of its lateral, vertical and torsional
   bridge loads (paper eq. 7), the largest change over the time it is on the bridge is below
   ``tolerance`` times the largest *dynamic part* of that load (load minus its static value)
   over the same time (:func:`simcore.coupling.common.dynamic_force_change`):

   .. math::

       r = \max_{j, c} \frac{\max_t |F^{(i)}_{jc} - F^{(i-1)}_{jc}|}
                            {\max(\max_t |F^{(i)}_{jc} - F^{static}_{jc}|,\ F_{floor,c})}
         < \mathrm{tol}

   The static loads are :math:`2 P_0` vertical, 0 lateral and :math:`2 e P_0` torsional; the
   floors :math:`F_{floor}` are :data:`~simcore.coupling.common.DYNAMIC_FORCE_FLOOR` times the
   static axle load (lateral, vertical) and that times the half gauge (torsion), so that a
   load whose dynamic part is (nearly) zero, e.g. by symmetry, does not divide by zero.
   Measured against the total load, which is mostly static weight, a 1 % tolerance left the
   dynamic forces far less accurate than 1 % (docs/physics.md, "Solvers").

Both subsystems are linear and time invariant between iterations and are integrated whole:
the cars by :func:`simcore.newmark.newmark_lti` (response to the irregularity once, then
only the bridge-induced part from the time the first wheelset reaches the bridge, by
superposition), the bridge by :func:`simcore.newmark.newmark_modal`. ``iterations`` counts
bridge runs; the reported bridge response is the last run, under the last wheel forces.
"""

from __future__ import annotations

import time

import numpy as np

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import (
    WheelPaths,
    integrate_bridge,
    observation_displacement,
    rail_motion,
)
from simcore.coupling.car31_coupled import solve_car31_coupled
from simcore.coupling.car31_output import bridge_force, build_result
from simcore.coupling.car31_system import (
    WheelForces,
    bridge_inputs,
    car_response,
    global_forces,
    irregularity_inputs,
    point_forces,
    prepare_passage,
)
from simcore.coupling.common import DYNAMIC_FORCE_FLOOR, dynamic_force_change_at_points
from simcore.errors import ConvergenceError
from simcore.result import PassageResult


def force_change(new: np.ndarray, old: np.ndarray, paths: WheelPaths,
                 geometry: tuple[float, float, float], p0: np.ndarray) -> float:
    """Largest relative change of the dynamic part of any wheelset's lateral, vertical or
    torsional bridge load (module doc, step 4).

    Parameters
    ----------
    new, old : (3, n_on) arrays
        Bridge loads (:meth:`WheelForces.components`) of this and the previous iteration at
        the on-bridge points of ``paths``.
    paths : WheelPaths
        Where each wheelset is on the bridge.
    geometry : (float, float, float)
        Track eccentricity, half gauge and rail height [m] (:meth:`WheelForces.components`).
    p0 : (n_wheelsets,) array
        Static wheel load of every wheelset [N].
    """
    static = WheelForces(p0, p0, np.zeros_like(p0), np.zeros_like(p0)).components(*geometry)
    axle = 2.0 * p0[None, :] * np.array([1.0, 1.0, geometry[1]])[:, None]
    wheel = paths.wheel_index
    return dynamic_force_change_at_points(new, old, static[:, wheel], wheel,
                                          DYNAMIC_FORCE_FLOOR * axle[:, wheel])


def solve_car31_iterative(
    config: PassageConfig,
    *,
    bridge: BridgeModel | None = None,
    relaxation: float = 1.0,
    stiffness_factor: float = 1.0,
) -> PassageResult:
    """Iterative (staggered) solution of the car31 passage.

    Parameters
    ----------
    config : PassageConfig
    bridge : BridgeModel, optional
        A prebuilt bridge for ``config.bridge``.
    relaxation : float
        Under-relaxation :math:`\\omega \\in (0, 1]` of the wheel forces passed to the bridge,
        :math:`F \\leftarrow \\omega F^{(i)} + (1-\\omega) F^{(i-1)}`.
    stiffness_factor : float
        Multiplies every suspension stiffness (verification: a stiff car tends to moving
        masses).

    Raises
    ------
    ConvergenceError
        If ``solver.max_iterations`` bridge runs do not reach ``solver.tolerance``.
    VehicleInstabilityError
        If the linear car is unstable at the speed.
    """
    if not 0.0 < relaxation <= 1.0:
        raise ValueError(f"relaxation must be in (0, 1], got {relaxation}")
    start = time.perf_counter()
    sc = config.solver
    dt, beta, gamma, v = sc.dt_s, sc.newmark_beta, sc.newmark_gamma, config.speed_m_s
    setup = prepare_passage(config, bridge, stiffness_factor)
    basis, train, layout, track, paths = (setup.basis, setup.train, setup.layout, setup.track,
                                          setup.paths)
    e, h = config.bridge.track_eccentricity_m, config.bridge.rail_height_above_shear_centre_m
    b0 = 0.5 * config.train.track_gauge_m
    p0 = train.static_wheel_loads_n
    geometry = (e, b0, h)

    rigid = car_response(train, irregularity_inputs(config, layout, track), dt, beta, gamma)
    vehicle = rigid
    # the iteration needs the forces at the on-bridge points only; the whole grid (for the
    # result) is built once at the end, or every time when relaxed forces must be kept
    forces = point_forces(vehicle, layout, paths, p0)
    loads = forces.components(*geometry)
    relaxed = global_forces(vehicle, layout, p0) if relaxation != 1.0 else None
    runs: list[np.ndarray] = []
    residuals: list[float] = []
    converged = False
    while True:
        response = integrate_bridge(basis, bridge_force(basis, paths, forces, geometry), dt,
                                    beta=beta, gamma=gamma)
        runs.append(observation_displacement(basis, response))
        if converged:
            break
        if len(runs) >= sc.max_iterations:
            last = f"{residuals[-1]:.3g}" if residuals else "not yet evaluated"
            raise ConvergenceError(
                f"car31 iteration not converged in {len(runs)} bridge runs: residual "
                f"{last}, tolerance {sc.tolerance}", iterations=len(runs), residuals=residuals)
        rail = rail_motion(paths, response, v, eccentricity_m=e, rail_height_m=h, at_points=True)
        moved = bridge_inputs(rail, paths, layout, train.n_cars)
        vehicle = rigid + car_response(train, moved, dt, beta, gamma).shifted(
            layout.window_start, layout.n_local)
        new = point_forces(vehicle, layout, paths, p0)
        new_loads = new.components(*geometry)
        residuals.append(force_change(new_loads, loads, paths, geometry, p0))
        converged = residuals[-1] < sc.tolerance
        if relaxed is None:
            forces, loads = new, new_loads
        else:
            forces = _relax(new, forces, relaxation)
            loads = forces.components(*geometry)
            relaxed = _relax(global_forces(vehicle, layout, p0), relaxed, relaxation)
    grid_forces = global_forces(vehicle, layout, p0) if relaxed is None else relaxed
    return build_result(
        config, basis, response, layout, train, vehicle, grid_forces, track,
        converged=converged, iterations=len(runs), residuals=tuple(residuals),
        runs=tuple(runs), wall_time_s=time.perf_counter() - start,
        solver_info={"method": "iterative", "relaxation": relaxation})


def _relax(new: WheelForces, old: WheelForces, omega: float) -> WheelForces:
    """omega * new + (1 - omega) * old."""
    return WheelForces(*(omega * a + (1 - omega) * b for a, b in zip(
        (new.p_left, new.p_right, new.h_left, new.h_right),
        (old.p_left, old.p_right, old.h_left, old.h_right), strict=True)))


def solve_car31(config: PassageConfig) -> PassageResult:
    """The car31 passage with the configured ``solver.method`` (iterative or coupled)."""
    if config.solver.method == "coupled":
        return solve_car31_coupled(config)
    return solve_car31_iterative(config)
