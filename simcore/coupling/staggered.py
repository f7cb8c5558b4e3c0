r"""The staggered (iterative) train-bridge coupling of paper 2.4, for any
:class:`~simcore.coupling.vehicle.RailVehicle`.

1. The vehicle runs over the irregular track on a rigid bridge; its loads on the track at the
   on-bridge contact points are recorded.
2. The bridge (:func:`simcore.coupling.bridge_response.integrate_bridge`) is solved under
   those loads (run 1).
3. The vehicle runs again on the moved bridge (rail inputs = irregularity + bridge motion under
   the contacts), giving new loads; the bridge is solved again under them (run 2), and so on.
4. The iteration has converged when, for every contact and each of its lateral, vertical and
   torsional bridge loads (paper eq. 7, :meth:`ContactLoads.components`), the largest change
   over the time it is on the bridge is below ``tolerance`` times the largest *dynamic part* of
   that load (load minus its static value) over the same time (:func:`load_change`):

   .. math::

       r = \max_{j, c} \frac{\max_t |F^{(i)}_{jc} - F^{(i-1)}_{jc}|}
                            {\max(\max_t |F^{(i)}_{jc} - F^{static}_{jc}|,\ F_{floor,jc})}
         < \mathrm{tol}

   The static loads are :math:`P_0` vertical (the contact's static load), 0 lateral and
   :math:`e P_0` torsional; the floors :math:`F_{floor}` are :data:`DYNAMIC_FORCE_FLOOR` times
   :math:`P_0` (lateral, vertical) and that times the vehicle's half gauge (torsion), so that
   a load whose dynamic part is (nearly) zero, e.g. by symmetry, does not divide by zero.
   Measured against the total load, which is mostly static weight, a 1 % tolerance left the
   dynamic forces far less accurate than 1 % (docs/physics.md, "Iteration").
5. The bridge is solved once more under the converged loads, so that the reported bridge
   response and the reported contact loads belong together.

``iterations`` counts bridge runs; a vehicle that does not interact
(:attr:`RailVehicle.interacts` false: moving forces) takes one bridge run and no residual.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np

from simcore.coupling.bridge_response import (
    WheelPaths,
    integrate_bridge,
    observation_displacement,
    rail_motion,
)
from simcore.coupling.common import PassageContext, passage_result
from simcore.coupling.vehicle import ContactLoads, RailVehicle
from simcore.errors import ConvergenceError
from simcore.result import PassageResult

State = TypeVar("State")

#: Floor of the dynamic force scale in :func:`load_change`, as a fraction of the static load: a
#: channel whose dynamic part stays below it (137 N on a 137 kN axle) is near-static and
#: converged once it changes by less than ``tolerance`` times the floor (1.4 N at 1 %).
DYNAMIC_FORCE_FLOOR = 1.0e-3


def load_change(new: np.ndarray, old: np.ndarray, paths: WheelPaths, static_n: np.ndarray,
                half_gauge_m: float, eccentricity_m: float) -> float:
    """The residual :math:`r` of the module doc (step 4) [-]; 0 when no contact is on the
    bridge.

    Parameters
    ----------
    new, old : (3, n_on) arrays
        :meth:`ContactLoads.components` of this and the previous iteration at the on-bridge
        points of ``paths`` [N, N, N m].
    paths : WheelPaths
        Where each contact is on the bridge.
    static_n : (n_contacts,) array
        Static vertical load of every contact [N].
    half_gauge_m, eccentricity_m : float
        Lever of the torsional floor and track eccentricity [m].
    """
    wheel = paths.wheel_index
    if wheel.size == 0:
        return 0.0
    static = ContactLoads(static_n).components(eccentricity_m, 0.0)
    floor = DYNAMIC_FORCE_FLOOR * (static_n[None, :]
                                   * np.array([1.0, 1.0, half_gauge_m])[:, None])
    order = np.argsort(wheel, kind="stable")
    first = np.flatnonzero(np.diff(wheel[order], prepend=-1))

    def peak(a: np.ndarray) -> np.ndarray:
        """Largest magnitude over each contact's on-bridge points."""
        return np.maximum.reduceat(np.abs(a[..., order]), first, axis=-1)

    change = peak(new - old)
    dynamic = peak(new - static[:, wheel])
    return float(np.max(change / np.maximum(dynamic, floor[:, wheel][..., order][..., first])))


def solve_staggered(context: PassageContext, vehicle: RailVehicle[State], *,
                    relaxation: float = 1.0) -> PassageResult:
    r"""Staggered solution of the passage of ``vehicle`` (module doc).

    Parameters
    ----------
    context : PassageContext
        Configuration (speed, track geometry on the bridge, solver settings) and the bridge's
        generalised coordinates (those of ``vehicle.paths``).
    vehicle : RailVehicle
        The vehicle model over the passage's time grid.
    relaxation : float
        Under-relaxation :math:`\omega \in (0, 1]` of the loads passed to the bridge,
        :math:`F \leftarrow \omega F^{(i)} + (1-\omega) F^{(i-1)}`.

    Raises
    ------
    ValueError
        If ``relaxation`` is outside (0, 1].
    ConvergenceError
        If ``solver.max_iterations`` bridge runs do not reach ``solver.tolerance``.
    """
    if not 0.0 < relaxation <= 1.0:
        raise ValueError(f"relaxation must be in (0, 1], got {relaxation}")
    config, basis = context.config, context.basis
    sc = config.solver
    e, h = config.bridge.track_eccentricity_m, config.bridge.rail_height_above_shear_centre_m
    paths = vehicle.paths
    rigid = vehicle.rigid_state()
    state = rigid
    loads = vehicle.loads(state)
    components = loads.components(e, h)
    runs: list[np.ndarray] = []
    residuals: list[float] = []
    converged = not vehicle.interacts
    while True:
        response = integrate_bridge(
            basis, loads.generalized_force(basis, paths, eccentricity_m=e, rail_height_m=h),
            sc.dt_s, beta=sc.newmark_beta, gamma=sc.newmark_gamma)
        runs.append(observation_displacement(basis, response))
        if converged:
            break
        rail = rail_motion(paths, response, config.speed_m_s, eccentricity_m=e,
                           rail_height_m=h)
        state = vehicle.moved_state(rigid, rail)
        new = vehicle.loads(state)
        new_components = new.components(e, h)
        residuals.append(load_change(new_components, components, paths, vehicle.static_loads_n,
                                     vehicle.half_gauge_m, e))
        converged = residuals[-1] < sc.tolerance
        if not converged and len(runs) >= sc.max_iterations:
            raise ConvergenceError(
                f"{vehicle.name} iteration not converged in {len(runs)} bridge runs: residual "
                f"{residuals[-1]:.3g}, tolerance {sc.tolerance}", iterations=len(runs),
                residuals=residuals)
        if relaxation == 1.0:
            loads, components = new, new_components
        else:
            loads = new.relaxed(loads, relaxation)
            components = loads.components(e, h)
    info = dict(vehicle.solver_info)
    if vehicle.interacts:
        info.update({"method": "iterative", "relaxation": relaxation})
    return passage_result(
        context, response, vehicle.output(state), time_s=vehicle.time_s,
        wheel_forces_n=paths.grid(loads.vertical_n), iterations=len(runs),
        residuals=tuple(residuals), iteration_histories=tuple(runs) if vehicle.interacts else (),
        solver_info=info)
