r"""Monolithic (coupled) solution of the car31 train-bridge system.

The bridge modal coordinates :math:`q` and every car's independent DOFs :math:`x_k` are
advanced together by :class:`simcore.newmark.NewmarkStepper` with time-varying matrices.
For a car, the bridge part of its rail inputs is :math:`u_p = G q`, :math:`\dot y_r = Y\dot q
+ V Y' q`, with :math:`G` (8, n) the rows :math:`\phi_w + e\phi_\theta` (bounce) and
:math:`\phi_\theta` (roll) and :math:`Y` the rows :math:`\phi_v + h \phi_\theta` at its
wheelsets (primes: d/dx). With :math:`\dot u_p = G\dot q + V G' q`,
:math:`\ddot u_p = G\ddot q + 2VG'\dot q + V^2 G'' q`, the car equation of
:mod:`simcore.vehicle.car31` and the bridge load :math:`G^T(2P_0 - \Lambda) + Y^T H` give

.. math::

    \begin{aligned}
    M_{qq} &= I + G^T M_{pp} G, &
    C_{qq} &= 2\zeta\Omega + G^T (2V M_{pp} G' + C_{pp} G) + Y^T L_r Y, \\
    K_{qq} &= \Omega^2 + G^T (V^2 M_{pp} G'' + V C_{pp} G' + K_{pp} G) + V Y^T L_r Y', &
    C_{qx} &= G^T C_{pi} + Y^T L_v, \quad K_{qx} = G^T K_{pi}, \\
    C_{xq} &= C_{ip} G - B Y, & K_{xq} &= K_{ip} G + V C_{ip} G' - V B Y',
    \end{aligned}

with :math:`L_v, L_r` the creep-force rows of :class:`simcore.vehicle.car31.Car31` (the
lateral force on the rail is :math:`H = -(L_v \dot x + L_r \dot y_r)`). The irregularity
inputs enter the right-hand side. The step loop is a Python loop (time-varying system); the
wheel forces afterwards use the same output equations as the iterative solver.
"""

from __future__ import annotations

import time

import numpy as np

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import (
    BridgeBasis,
    WheelPaths,
    observation_displacement,
    rail_motion,
)
from simcore.coupling.car31_output import car31_info, complete_result
from simcore.coupling.car31_system import (
    CarResponse,
    RailInputs,
    TimeLayout,
    bridge_inputs,
    car_outputs,
    global_forces,
    irregularity_inputs,
    prepare_passage,
)
from simcore.coupling.common import bridge_result
from simcore.newmark import NewmarkResult, NewmarkStepper
from simcore.result import PassageResult
from simcore.vehicle.car31 import INDEPENDENT
from simcore.vehicle.train import WHEELSETS_PER_CAR, Train31

N_IN = 2 * WHEELSETS_PER_CAR  #: inputs per car
N_DOFS = len(INDEPENDENT)  #: independent DOFs per car (23)


def solve_car31_coupled(config: PassageConfig, *, bridge: BridgeModel | None = None
                        ) -> PassageResult:
    """Monolithic Newmark solution of the car31 passage (no iteration: ``iterations = 1``)."""
    start = time.perf_counter()
    sc = config.solver
    dt, v = sc.dt_s, config.speed_m_s
    setup = prepare_passage(config, bridge)
    basis, train, layout, track, paths = (setup.basis, setup.train, setup.layout, setup.track,
                                          setup.paths)
    e, h = config.bridge.track_eccentricity_m, config.bridge.rail_height_above_shear_centre_m
    irr = irregularity_inputs(config, layout, track)
    rows = _rows(paths, e, h)
    nb, nc, nx = basis.size, train.n_cars, N_DOFS
    size = nb + nc * nx
    first = int(layout.car_start_step.min())
    n_total = layout.n_steps - first
    u, ud, ua = (np.zeros((n_total, size)) for _ in range(3))
    stepper = NewmarkStepper(dt, beta=sc.newmark_beta, gamma=sc.newmark_gamma)
    p0 = train.static_wheel_loads_n
    points = _points_by_step(paths, layout.n_steps)
    bridge_matrices = basis.matrices()
    for i in range(1, n_total):
        n = first + i
        m, c, k, f = _system(basis, bridge_matrices, train, layout, irr, rows, points,
                             paths.wheel_index, p0, n, v)
        u[i], ud[i], ua[i] = stepper.step(m, c, k, f, u[i - 1], ud[i - 1], ua[i - 1])
    g = slice(-first, None)
    response = NewmarkResult(u[g, :nb], ud[g, :nb], ua[g, :nb], dt, sc.newmark_beta,
                             sc.newmark_gamma, "coupled-step-loop")
    vehicle = _vehicle(train, layout, irr, paths, response, (u, ud, ua), first, nb, v, e, h)
    forces = global_forces(vehicle, layout, p0)
    result = bridge_result(
        config, basis, response, layout.time_s, converged=True, iterations=1,
        wall_time_s=time.perf_counter() - start,
        iteration_histories=(observation_displacement(basis, response),),
        wheel_forces_n=np.where(paths.on, forces.p_left + forces.p_right, 0.0),
        solver_info={**car31_info(config, basis, train), "method": "coupled",
                     "system_size": size})
    complete_result(result, config, basis, layout, train, vehicle, forces, track)
    return result


def _rows(paths: WheelPaths, e: float, h: float) -> dict[str, np.ndarray]:
    """Bridge rows of every on-bridge point: bounce, roll, lateral and their x-derivatives."""
    s = paths.shapes
    w_x, v_x, th_x = paths.slopes
    return {"z": s.w + e * s.theta, "z1": w_x + e * th_x, "z2": s.w_xx,
            "phi": s.theta, "phi1": th_x, "phi2": np.zeros_like(s.theta),
            "y": s.v + h * s.theta, "y1": v_x + h * th_x}


def _points_by_step(paths: WheelPaths, n_steps: int) -> list[np.ndarray]:
    """Indices of the on-bridge points at each global step."""
    order = np.argsort(paths.step_index, kind="stable")
    bounds = np.searchsorted(paths.step_index[order], np.arange(n_steps + 1))
    return [order[bounds[n]:bounds[n + 1]] for n in range(n_steps)]


def _system(basis: BridgeBasis, bridge_matrices: tuple[np.ndarray, ...], train: Train31,
            layout: TimeLayout, irr: RailInputs, rows: dict[str, np.ndarray],
            points: list[np.ndarray], wheel_of: np.ndarray, p0: np.ndarray, n: int, v: float
            ) -> tuple[np.ndarray, ...]:
    """Coupled (M, C, K, f) at global step ``n``; ``bridge_matrices`` of the basis."""
    nb, nx = basis.size, N_DOFS
    size = nb + train.n_cars * nx
    m = np.zeros((size, size))
    c = np.zeros((size, size))
    k = np.zeros((size, size))
    f = np.zeros(size)
    m[:nb, :nb], c[:nb, :nb], k[:nb, :nb] = bridge_matrices
    on = points[n] if 0 <= n < len(points) else np.zeros(0, dtype=int)
    by_car: dict[int, list[int]] = {}
    for idx in on:
        by_car.setdefault(int(wheel_of[idx]) // WHEELSETS_PER_CAR, []).append(int(idx))
    for kc, car in enumerate(train.cars):
        sl = slice(nb + kc * nx, nb + (kc + 1) * nx)
        mm, cc, kk = car.matrices
        m[sl, sl], c[sl, sl], k[sl, sl] = mm, cc, kk
        loc = n - int(layout.car_start_step[kc])
        if not 0 <= loc < layout.n_local:
            continue
        r, rd, rdd, yd = (a[loc, 0] for a in (irr.u, irr.u_dot, irr.u_ddot, irr.y_dot))
        k_ip, c_ip, b_i = car.input_matrices
        cm = car.contact_matrices
        lat_v, lat_r = car.lateral_force_matrices
        f[sl] = -k_ip @ r - c_ip @ rd + b_i @ yd
        mats = {key: np.zeros((N_IN, nb)) for key in ("g", "g1", "g2", "y", "y1")}
        static = np.zeros(N_IN)
        for idx in by_car.get(kc, []):
            j = int(wheel_of[idx]) % WHEELSETS_PER_CAR
            for off, key in ((0, "z"), (1, "phi")):
                mats["g"][2 * j + off] = rows[key][idx]
                mats["g1"][2 * j + off] = rows[key + "1"][idx]
                mats["g2"][2 * j + off] = rows[key + "2"][idx]
            mats["y"][2 * j:2 * j + 2] = rows["y"][idx]
            mats["y1"][2 * j:2 * j + 2] = rows["y1"][idx]
            static[2 * j] = 2 * p0[kc * WHEELSETS_PER_CAR + j]
        if not by_car.get(kc):
            continue
        g, g1, g2, y, y1 = (mats[key] for key in ("g", "g1", "g2", "y", "y1"))
        bq = slice(0, nb)
        m[bq, bq] += g.T @ cm["m_pp"] @ g
        c[bq, bq] += g.T @ (2 * v * cm["m_pp"] @ g1 + cm["c_pp"] @ g) + y.T @ lat_r @ y
        k[bq, bq] += (g.T @ (v**2 * cm["m_pp"] @ g2 + v * cm["c_pp"] @ g1 + cm["k_pp"] @ g)
                      + v * y.T @ lat_r @ y1)
        c[bq, sl] = g.T @ cm["c_pi"] + y.T @ lat_v
        k[bq, sl] = g.T @ cm["k_pi"]
        c[sl, bq] = c_ip @ g - b_i @ y
        k[sl, bq] = k_ip @ g + v * c_ip @ g1 - v * b_i @ y1
        f[bq] += (g.T @ (static - cm["m_pp"] @ rdd - cm["c_pp"] @ rd - cm["k_pp"] @ r)
                  - y.T @ lat_r @ yd)
    return m, c, k, f


def _vehicle(train: Train31, layout: TimeLayout, irr: RailInputs, paths: WheelPaths,
             response: NewmarkResult, states: tuple[np.ndarray, ...], first: int, nb: int,
             v: float, e: float, h: float) -> CarResponse:
    """Wheel forces and floor accelerations of the cars from the coupled states."""
    rail = rail_motion(paths, response, v, eccentricity_m=e, rail_height_m=h, at_points=True)
    moved = bridge_inputs(rail, paths, layout, train.n_cars)
    w0 = layout.window_start
    n, nx = layout.n_local, N_DOFS
    parts = [np.zeros((n, train.n_cars, WHEELSETS_PER_CAR)) for _ in range(5)]
    for kc, car in enumerate(train.cars):
        inputs = []
        for a, b in zip((irr.u, irr.u_dot, irr.u_ddot, irr.y_dot),
                        (moved.u, moved.u_dot, moved.u_ddot, moved.y_dot), strict=True):
            total = a[:, 0].copy()
            total[w0:] += b[:, kc]
            inputs.append(total)
        g0 = int(layout.car_start_step[kc]) - first
        sl = slice(nb + kc * nx, nb + (kc + 1) * nx)
        x, xd, xdd = (st[g0:g0 + n, sl] for st in states)
        values = car_outputs(car, *(a.T for a in (*inputs, x, xd, xdd)))
        for part, value in zip(parts, values, strict=True):
            part[:, kc] = value.T
    return CarResponse(*parts)
