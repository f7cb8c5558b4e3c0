r"""Sprung mass crossing the bridge (``train.model = "sprung_mass"``), two ways.

*Iterative* (paper 2.4): the vehicle runs on the rigid rail, the bridge is solved under the
resulting contact force, the vehicle again on the moved bridge, until the contact force changes
by less than ``solver.tolerance`` times its dynamic part :math:`\max_t |P - m g|` while on the
bridge (:func:`simcore.coupling.common.dynamic_force_change`).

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

import logging
import time

import numpy as np

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import (
    BridgeBasis,
    WheelPaths,
    generalized_force,
    integrate_bridge,
    observation_displacement,
    rail_motion,
    select_basis,
    wheel_paths,
)
from simcore.coupling.common import (
    DYNAMIC_FORCE_FLOOR,
    bridge_result,
    default_tail_s,
    dynamic_force_change,
    passage_time_s,
)
from simcore.errors import ConvergenceError
from simcore.newmark import NewmarkResult, NewmarkStepper, newmark_modal
from simcore.result import PassageResult
from simcore.sprung_mass import SprungMass

logger = logging.getLogger(__name__)


def _setup(config: PassageConfig, bridge: BridgeModel | None
           ) -> tuple[BridgeBasis, WheelPaths, np.ndarray, SprungMass]:
    bridge = bridge or BridgeModel(config.bridge)
    basis = select_basis(bridge, config.solver.n_modes)
    t = passage_time_s(bridge.length_m, config.speed_m_s, 0.0, config.solver.dt_s,
                       tail_s=default_tail_s(basis))
    paths = wheel_paths(basis, config.speed_m_s * t[:, None])
    return basis, paths, t, SprungMass.from_config(config.train)


def solve_sprung_mass(config: PassageConfig, *, bridge: BridgeModel | None = None
                      ) -> PassageResult:
    """Dispatch on ``config.solver.method`` (``"iterative"`` or ``"coupled"``)."""
    if config.solver.method == "coupled":
        return solve_sprung_mass_coupled(config, bridge=bridge)
    return solve_sprung_mass_iterative(config, bridge=bridge)


def solve_sprung_mass_iterative(config: PassageConfig, *, bridge: BridgeModel | None = None
                                ) -> PassageResult:
    """Staggered iteration of paper 2.4 over the whole passage.

    Raises
    ------
    ConvergenceError
        If ``solver.max_iterations`` bridge runs do not reach ``solver.tolerance``.
    """
    start = time.perf_counter()
    basis, paths, t, vehicle = _setup(config, bridge)
    sol, e, v = config.solver, config.bridge.track_eccentricity_m, config.speed_m_s
    force = np.full(paths.on.shape, vehicle.weight_n)  # run 0: vehicle on the rigid rail
    residuals: list[float] = []
    runs: list[np.ndarray] = []
    response: NewmarkResult | None = None
    for _ in range(sol.max_iterations):
        q_force = generalized_force(basis, paths, force, eccentricity_m=e)
        response = integrate_bridge(basis, q_force, sol.dt_s, beta=sol.newmark_beta,
                                    gamma=sol.newmark_gamma)
        runs.append(observation_displacement(basis, response))
        rail = rail_motion(paths, response, v, eccentricity_m=e)
        car = newmark_modal(
            np.array([vehicle.omega_rad_s]), np.array([vehicle.damping_ratio]),
            vehicle.base_excitation(rail.vertical_m, rail.vertical_velocity_m_s), sol.dt_s,
            beta=sol.newmark_beta, gamma=sol.newmark_gamma)
        new_force = vehicle.contact_force_n(car.displacement, car.velocity, rail.vertical_m,
                                            rail.vertical_velocity_m_s)
        residuals.append(dynamic_force_change(new_force, force, vehicle.weight_n, paths.on,
                                              DYNAMIC_FORCE_FLOOR * vehicle.weight_n))
        force = new_force
        logger.debug("sprung mass iteration %d: residual %.3g", len(runs), residuals[-1])
        if residuals[-1] < sol.tolerance:
            break
    else:
        raise ConvergenceError(
            f"sprung-mass iteration did not reach tolerance {sol.tolerance:g} in "
            f"{sol.max_iterations} iterations (last residual {residuals[-1]:.3g})",
            iterations=len(runs), residuals=residuals)
    assert response is not None  # max_iterations >= 1
    result = bridge_result(config, basis, response, t, converged=True, iterations=len(runs),
                           wall_time_s=time.perf_counter() - start, residuals=tuple(residuals),
                           iteration_histories=tuple(runs),
                           wheel_forces_n=np.where(paths.on, force, 0.0),
                           solver_info={"method": "iterative"})
    result.vehicle_indices.update(_vehicle_indices(vehicle, force[:, 0], paths.on[:, 0]))
    return result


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
    basis, paths, t, vehicle = _setup(config, bridge)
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
