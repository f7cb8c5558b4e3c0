r"""Monolithic (coupled) train-bridge solution for any
:class:`~simcore.coupling.vehicle.CoupledVehicle`.

The bridge coordinates :math:`q` and the vehicle's independent DOFs :math:`x` are advanced
together by :class:`simcore.newmark.NewmarkStepper` with time-varying matrices. The vehicle is
driven by rail inputs :math:`u` (one per input channel; each channel belongs to a contact and
reads the rail's vertical :math:`w + e\theta`, roll :math:`\theta` or lateral
:math:`v + h\theta` motion there) and loads the rail with :math:`L`:

.. math::

    M \ddot x + C \dot x + K x = -(K_{xu} u + C_{xu} \dot u), \qquad
    L = S - (M_{uu} \ddot u + C_{uu} \dot u + K_{uu} u + C_{ux} \dot x + K_{ux} x),

with :math:`S` the static loads. On the bridge :math:`u = r + G q` (:math:`r` the
irregularity, :math:`G` the rows of the channels' shapes at the contacts, primes d/dx),
:math:`\dot u = \dot r + G\dot q + V G' q`, :math:`\ddot u = \ddot r + G\ddot q + 2VG'\dot q
+ V^2 G'' q`, and the bridge load is :math:`G^T L`, so

.. math::

    \begin{aligned}
    M_{qq} &= M_b + G^T M_{uu} G, &
    C_{qq} &= C_b + G^T (2V M_{uu} G' + C_{uu} G), \\
    K_{qq} &= K_b + G^T (V^2 M_{uu} G'' + V C_{uu} G' + K_{uu} G), &
    C_{qx} &= G^T C_{ux}, \quad K_{qx} = G^T K_{ux}, \\
    C_{xq} &= C_{xu} G, & K_{xq} &= K_{xu} G + V C_{xu} G', \\
    f_q &= G^T (S - M_{uu}\ddot r - C_{uu}\dot r - K_{uu} r), & f_x &= -(K_{xu} r + C_{xu}\dot r),
    \end{aligned}

with only the channels whose contact is on the bridge in :math:`G`. For the car31 train this
is the system derived in docs/physics.md ("Solvers"), for the sprung mass the one of
:mod:`simcore.coupling.sprung_mass`. The step loop is a Python loop (time-varying system).
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
import scipy.linalg

from simcore.coupling.bridge_response import (
    WheelPaths,
    observation_displacement,
    rail_motion,
)
from simcore.coupling.common import PassageContext, passage_result
from simcore.coupling.vehicle import CoupledVehicle, InputMatrices
from simcore.newmark import NewmarkResult, NewmarkStepper
from simcore.result import PassageResult

State = TypeVar("State")


def _channel_rows(paths: WheelPaths, eccentricity_m: float, rail_height_m: float
                  ) -> np.ndarray:
    """Rows of every channel kind at the on-bridge points, ``(3 derivatives, 3 kinds, n_on,
    n_basis)``: value, d/dx and d2/dx2 of vertical, roll and lateral."""
    s = paths.shapes
    w_x, v_x, th_x = paths.slopes
    zero = np.zeros_like(s.theta)
    return np.array([
        [s.w + eccentricity_m * s.theta, s.theta, s.v + rail_height_m * s.theta],
        [w_x + eccentricity_m * th_x, th_x, v_x + rail_height_m * th_x],
        [s.w_xx, zero, zero]])


def _active_channels(paths: WheelPaths, contact: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(channel, point, valid) ``(n_steps, n_max)`` of the input channels whose contact is on
    the bridge at each step, padded to the step with the most (``valid`` false on the pads,
    whose channel and point are 0)."""
    channels = [np.flatnonzero(contact == j) for j in range(paths.on.shape[1])]
    counts = np.array([channels[j].size for j in paths.wheel_index], dtype=int)
    point = np.repeat(np.arange(paths.wheel_index.size), counts)
    channel = (np.concatenate([channels[j] for j in paths.wheel_index]) if point.size
               else np.zeros(0, dtype=int))
    step = paths.step_index[point]
    order = np.argsort(step, kind="stable")
    point, channel, step = point[order], channel[order], step[order]
    n_steps = paths.on.shape[0]
    per_step = np.bincount(step, minlength=n_steps)
    start = np.concatenate([[0], np.cumsum(per_step)[:-1]])
    slot = np.arange(step.size) - start[step]
    n_max = int(per_step.max()) if step.size else 0
    out_channel = np.zeros((n_steps, n_max), dtype=int)
    out_point = np.zeros((n_steps, n_max), dtype=int)
    valid = np.zeros((n_steps, n_max), dtype=bool)
    out_channel[step, slot], out_point[step, slot], valid[step, slot] = channel, point, True
    return out_channel, out_point, valid


#: Largest ``n_steps * size**2`` assembled in one piece (beyond it the system is assembled in
#: chunks of :data:`CHUNK_STEPS` steps and stepped one step at a time).
MAX_BATCH = 4_000_000
CHUNK_STEPS = 32


def solve_monolithic(context: PassageContext, vehicle: CoupledVehicle[State]
                     ) -> PassageResult:
    """Monolithic Newmark solution of the passage of ``vehicle`` over ``context.basis``
    (module doc; no iteration: ``iterations = 1``)."""
    config, basis = context.config, context.basis
    sc = config.solver
    v = config.speed_m_s
    e, h = config.bridge.track_eccentricity_m, config.bridge.rail_height_above_shear_centre_m
    paths = vehicle.paths
    contact, kind = vehicle.input_channels
    mats: InputMatrices = vehicle.input_matrices
    rows = _channel_rows(paths, e, h)
    channel, point, valid = _active_channels(paths, contact)
    r, r_d, r_dd = vehicle.irregularity_inputs()
    first = vehicle.first_step
    n_steps = paths.on.shape[0]
    n_total = n_steps - first
    nb, nx = basis.size, vehicle.n_dofs
    size = nb + nx
    base = [scipy.linalg.block_diag(a, b) for a, b in zip(
        basis.matrices(), vehicle.dof_matrices, strict=True)]
    bq, xs = slice(0, nb), slice(nb, size)

    def assemble(i0: int, i1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(M, C, K, f) of the steps ``i0 <= i < i1`` counted from ``first``, stacked."""
        n = i1 - i0
        m, c, k = (np.repeat(mat[None], n, axis=0) for mat in base)
        f = np.zeros((n, size))
        f[:, xs] = -(r[i0:i1] @ mats.kxu.T + r_d[i0:i1] @ mats.cxu.T)
        lo, hi = max(first + i0, 0), min(first + i1, n_steps)
        if channel.shape[1] == 0 or lo >= hi:
            return m, c, k, f
        at, ri = slice(lo - first - i0, hi - first - i0), slice(lo - first, hi - first)
        a, pts, ok = channel[lo:hi], point[lo:hi], valid[lo:hi, :, None]
        g, g1, g2 = (np.where(ok, rows[d][kind[a], pts], 0.0) for d in range(3))
        gt = np.swapaxes(g, 1, 2)
        pair = (a[:, :, None], a[:, None, :])
        muu, cuu, kuu = mats.muu[pair], mats.cuu[pair], mats.kuu[pair]
        m[at, bq, bq] += gt @ muu @ g
        c[at, bq, bq] += gt @ (2 * v * muu @ g1 + cuu @ g)
        k[at, bq, bq] += gt @ (v**2 * muu @ g2 + v * cuu @ g1 + kuu @ g)
        c[at, bq, xs] = gt @ mats.cux[a]
        k[at, bq, xs] = gt @ mats.kux[a]
        cxu = np.moveaxis(mats.cxu[:, a], 0, 1)  # (n, n_x, n_max)
        c[at, xs, bq] = cxu @ g
        k[at, xs, bq] = np.moveaxis(mats.kxu[:, a], 0, 1) @ g + v * cxu @ g1
        rhs = mats.static[a] - (mats.muu[a] @ r_dd[ri, :, None] + mats.cuu[a] @ r_d[ri, :, None]
                                + mats.kuu[a] @ r[ri, :, None])[..., 0]
        f[at, bq] = (gt @ rhs[..., None])[..., 0]
        return m, c, k, f

    stepper = NewmarkStepper(sc.dt_s, beta=sc.newmark_beta, gamma=sc.newmark_gamma)
    zero = np.zeros(size)
    if n_total * size**2 <= MAX_BATCH:
        m, c, k, f = assemble(0, n_total)
        u, ud, ua = stepper.run_varying(m, c, k, f, zero, zero)
    else:
        u, ud, ua = (np.zeros((n_total, size)) for _ in range(3))
        for i0 in range(1, n_total, CHUNK_STEPS):
            ms, cs, ks, fs = assemble(i0, min(i0 + CHUNK_STEPS, n_total))
            for j in range(fs.shape[0]):
                i = i0 + j
                u[i], ud[i], ua[i] = stepper.step(ms[j], cs[j], ks[j], fs[j], u[i - 1],
                                                  ud[i - 1], ua[i - 1])
    g_rows = slice(-first, None)
    response = NewmarkResult(u[g_rows, :nb], ud[g_rows, :nb], ua[g_rows, :nb], sc.dt_s,
                             sc.newmark_beta, sc.newmark_gamma, "coupled-step-loop")
    rail = rail_motion(paths, response, v, eccentricity_m=e, rail_height_m=h)
    state = vehicle.coupled_state(u[:, xs], ud[:, xs], ua[:, xs], rail)
    return passage_result(
        context, response, vehicle.output(state), time_s=vehicle.time_s,
        wheel_forces_n=paths.grid(vehicle.loads(state).vertical_n), iterations=1,
        iteration_histories=(observation_displacement(basis, response),),
        solver_info={**vehicle.solver_info, "method": "coupled", "system_size": size})
