r"""The car31 train-bridge system shared by the iterative and the coupled solver.

Time and space: global step :math:`n` is :math:`t_n = n \Delta t`; at :math:`t = 0` the first
wheelset enters the bridge (x = 0 at the left support). Cars are independent (paper 2.1), so
each car is integrated on its own window of equal length: it starts, at rest in static
equilibrium, with its first wheelset ``approach_length_m`` (to within :math:`V \Delta t`)
before the bridge, at global step :math:`\mathrm{round}(o_k / (V \Delta t)) - n_a`
(:math:`o_k` its offset behind the first wheelset, :math:`n_a` the approach in steps), and
runs until its last wheelset is ``RUNOUT_S`` past the bridge (so that zero-phase filters of
the wheel forces and car-body accelerations see no record edge while a wheel is on the
bridge); the bridge grid goes on for ``tail_s`` of free vibration. The irregularity is faded
in over the first half of the approach (:math:`s(d) = (1 - \cos(\pi d / D))/2`,
:math:`D` = approach / 2) so that the start does not kick the cars; the second half lets the
start-up transient decay.

Rail inputs of a wheelset (``z`` down, roll right side down, see :mod:`simcore.vehicle`):

.. math::

    z_w = z_v + w + e\theta, \qquad \phi_w = c + \theta, \qquad
    \dot y_{L,R} = \dot y_a \mp \dot g/2 + \dot v + h \dot\theta ,

with :math:`e` the track eccentricity and :math:`h` the rail height above the shear centre;
bridge rates include the convective terms (:class:`simcore.coupling.bridge_response.RailMotion`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simcore.config import PassageConfig
from simcore.coupling.bridge_response import RailMotion, WheelPaths, wheel_paths
from simcore.coupling.common import PassageContext, default_tail_s
from simcore.newmark import newmark_lti
from simcore.track.irregularity import CHANNELS, TrackIrregularity, generate_irregularity
from simcore.vehicle.car31 import LATERAL, VERTICAL, Car31
from simcore.vehicle.stability import check_stability
from simcore.vehicle.train import WHEELSETS_PER_CAR, Train31

_CH = {name: i for i, name in enumerate(CHANNELS)}
#: Time every car runs on past the bridge [s]: several periods of the 20 Hz wheel-force filter.
RUNOUT_S = 0.15


@dataclass(frozen=True)
class TimeLayout:
    """Global time grid (bridge) and per-car windows (vehicles)."""

    dt_s: float
    speed_m_s: float
    n_steps: int  #: global steps, t = 0 when the first wheelset enters the bridge
    n_local: int  #: steps of every car's window
    car_start_step: np.ndarray  #: (n_cars,) global step of each car's local step 0 (may be < 0)
    #: (n_wheelsets,) distance behind the first wheelset, car offsets rounded to whole steps [m]
    wheelset_offsets_m: np.ndarray
    x_m: np.ndarray  #: (n_steps, n_wheelsets) wheelset positions along the bridge [m]
    local_x_m: np.ndarray  #: (n_local, 4) positions of a car's wheelsets in its window [m]
    window_start: int  #: first local step with the car's first wheelset on the bridge

    @property
    def time_s(self) -> np.ndarray:
        """Global time points [s]."""
        return self.dt_s * np.arange(self.n_steps)

    def car_rows(self, k: int, start: int = 0) -> tuple[slice, slice]:
        """(global rows, local rows) of car ``k``'s window from local step ``start`` on,
        clipped to the global grid."""
        g0 = int(self.car_start_step[k])
        first = max(start, -g0)
        return slice(g0 + first, g0 + self.n_local), slice(first, self.n_local)


def time_layout(config: PassageConfig, train: Train31, dt: float, tail_s: float) -> TimeLayout:
    r"""Global grid and car windows; ``tail_s`` of free vibration after the last wheelset left.

    Each car's offset behind the first wheelset is rounded to a whole number of steps
    (an error below :math:`V \Delta t / 2`, 2 cm by default), so every car runs over the same
    track positions at the same local steps: identical cars on the rigid bridge then share one
    integration.
    """
    v = config.speed_m_s
    step = v * dt
    n_app = int(np.ceil(config.train.approach_length_m / step - 1e-9))
    car_steps = np.rint(train.car_front_offsets_m / step).astype(int)
    within = train.wheelset_offsets_m[:WHEELSETS_PER_CAR] - train.wheelset_offsets_m[0]
    offsets = (step * car_steps[:, None] + within[None, :]).ravel()
    n_local = (n_app + int(np.ceil((config.bridge.total_length_m + within[-1]) / step)) + 2
               + int(np.ceil(RUNOUT_S / dt)))
    n_steps = int(car_steps[-1]) - n_app + n_local + int(np.ceil(tail_s / dt))
    x = -offsets[None, :] + step * np.arange(n_steps)[:, None]
    local = -within[None, :] + step * (np.arange(n_local) - n_app)[:, None]
    return TimeLayout(dt, v, n_steps, n_local, car_steps - n_app, offsets, x, local, n_app)


@dataclass(frozen=True)
class RailInputs:
    """Rail inputs of every car on its window, arrays ``(n, n_cars, 8)`` (or ``(n, 1, 8)``
    when every car gets the same input).

    ``u`` bounce and roll of wheelsets 1-4 (z1, phi1, z2, phi2, ...) and their time
    derivatives; ``y_dot`` lateral rail velocities (left, right per wheelset).
    """

    u: np.ndarray
    u_dot: np.ndarray
    u_ddot: np.ndarray
    y_dot: np.ndarray


def _interleave(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 4) and (..., 4) -> (..., 8) as a1, b1, a2, b2, ..."""
    return np.stack([a, b], axis=-1).reshape(a.shape[:-1] + (2 * a.shape[-1],))


def irregularity_inputs(
    config: PassageConfig, layout: TimeLayout, track: TrackIrregularity
) -> RailInputs:
    """Irregularity inputs of a car, faded in over the first half of the approach.

    Every car runs over the same positions in its window, so the arrays are ``(n, 1, 8)``.
    """
    v = layout.speed_m_s
    r = track.at(layout.local_x_m)[:, None]  # (n, 1, 4, channels)
    fade = config.train.approach_length_m / 2.0
    d = v * layout.dt_s * np.arange(layout.n_local)
    if fade > 0:
        ramp = np.where(d < fade, 0.5 * (1 - np.cos(np.pi * d / fade)), 1.0)
        ramp_d = np.where(d < fade, 0.5 * np.pi / fade * np.sin(np.pi * d / fade), 0.0)
        ramp_dd = np.where(d < fade, 0.5 * (np.pi / fade) ** 2 * np.cos(np.pi * d / fade), 0.0)
    else:
        ramp, ramp_d, ramp_dd = np.ones_like(d), np.zeros_like(d), np.zeros_like(d)
    s, s1, s2 = (a[:, None, None] for a in (ramp, ramp_d, ramp_dd))

    def faded(col: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Value, d/dt, d2/dt2 of ramp * channel (d/dt = V d/dx)."""
        f, fx = r[..., _CH[col]], r[..., _CH[col + "_dx"]]
        fxx = r[..., _CH[col + "_dxx"]] if col + "_dxx" in _CH else np.zeros_like(f)
        return (s * f, v * (s1 * f + s * fx),
                v**2 * (s2 * f + 2 * s1 * fx + s * fxx))

    zv, zv_d, zv_dd = faded("vertical")
    cl, cl_d, cl_dd = faded("cross_level")
    _, ya_d, _ = faded("alignment")
    _, g_d, _ = faded("gauge")
    return RailInputs(_interleave(zv, cl), _interleave(zv_d, cl_d), _interleave(zv_dd, cl_dd),
                      _interleave(ya_d - 0.5 * g_d, ya_d + 0.5 * g_d))


def bridge_inputs(rail: RailMotion, paths: WheelPaths, layout: TimeLayout, n_cars: int
                  ) -> RailInputs:
    """Bridge-induced rail inputs of every car from local step ``layout.window_start`` on.

    ``rail`` is the bridge motion at the on-bridge points
    (:func:`~simcore.coupling.bridge_response.rail_motion`); each point goes to its car's
    window (zero where no wheel is on).
    """
    start = layout.window_start
    n = layout.n_local - start
    car = paths.wheel_index // WHEELSETS_PER_CAR
    row = paths.step_index - layout.car_start_step[car] - start
    inside = (row >= 0) & (row < n)
    flat = row[inside] * (n_cars * WHEELSETS_PER_CAR) + paths.wheel_index[inside]

    def local(values: np.ndarray) -> np.ndarray:
        out = np.zeros(n * n_cars * WHEELSETS_PER_CAR)
        out[flat] = values[inside]
        return out.reshape(n, n_cars, WHEELSETS_PER_CAR)

    z, z_d, z_dd = (local(a) for a in (rail.vertical_m, rail.vertical_velocity_m_s,
                                        rail.vertical_acceleration_m_s2))
    th, th_d, th_dd = (local(a) for a in (rail.torsion_rad, rail.torsion_velocity_rad_s,
                                           rail.torsion_acceleration_rad_s2))
    lat_d = local(rail.lateral_velocity_m_s)
    return RailInputs(_interleave(z, th), _interleave(z_d, th_d), _interleave(z_dd, th_dd),
                      _interleave(lat_d, lat_d))


@dataclass(frozen=True)
class CarResponse:
    """Dynamic wheel-rail forces and floor accelerations of the cars, arrays ``(n, n_cars, 4)``.

    ``dp_left/right`` are the changes of the wheel loads on the rails [N] (downward positive,
    add P0), ``h_left/right`` the lateral forces of the wheels on the rails [N] (along +y),
    ``floor`` the car-body floor accelerations (vertical over bogie 1, 2; lateral over 1, 2).
    """

    dp_left: np.ndarray
    dp_right: np.ndarray
    h_left: np.ndarray
    h_right: np.ndarray
    floor: np.ndarray

    def __add__(self, other: CarResponse) -> CarResponse:
        return CarResponse(*(a + b for a, b in zip(self._fields(), other._fields(), strict=True)))

    def _fields(self) -> tuple[np.ndarray, ...]:
        return (self.dp_left, self.dp_right, self.h_left, self.h_right, self.floor)

    def shifted(self, start: int, n: int) -> CarResponse:
        """Zero-padded to ``n`` steps with the data starting at step ``start``."""
        def pad(a: np.ndarray) -> np.ndarray:
            out = np.zeros((n,) + a.shape[1:])
            out[start:start + a.shape[0]] = a
            return out
        return CarResponse(*(pad(a) for a in self._fields()))


def integrate_car(car: Car31, force: np.ndarray, n_steps: int, dt: float, beta: float,
                  gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Newmark response ``(x, x', x'')`` of one car to ``force``, all DOF-major
    ``(23, n_steps * batch)`` (columns step-major, the batch inner).

    The lateral (sway, roll, yaw) and vertical (bounce, pitch) DOFs of the left-right symmetric
    car are decoupled and integrated separately.
    """
    m, c, k = car.matrices
    states = (np.empty_like(force), np.empty_like(force), np.empty_like(force))
    for group in (LATERAL, VERTICAL):
        g = np.array(group)
        sel = np.ix_(g, g)
        # a (n_steps, dofs, batch) view of DOF-major data: newmark_lti works on it uncopied
        steps = np.moveaxis(force[g].reshape(g.size, n_steps, -1), 0, 1)
        res = newmark_lti(m[sel], c[sel], k[sel], steps, dt, beta=beta, gamma=gamma)
        for state, history in zip(states, (res.displacement, res.velocity, res.acceleration),
                                  strict=True):
            state[g] = np.moveaxis(history, 1, 0).reshape(g.size, -1)
    return states


def car_outputs(car: Car31, u: np.ndarray, ud: np.ndarray, udd: np.ndarray, yd: np.ndarray,
                x: np.ndarray, xd: np.ndarray, xdd: np.ndarray) -> tuple[np.ndarray, ...]:
    """Dynamic wheel loads (left, right), lateral rail forces (left, right) and floor
    accelerations ``(4, m)`` of one car from its inputs ``(8, m)`` and states ``(23, m)``,
    DOF-major (any number ``m`` of columns: steps, or steps times batch)."""
    cm = car.contact_matrices
    lam = (cm["m_pp"] @ udd + cm["c_pi"] @ xd + cm["k_pi"] @ x + cm["c_pp"] @ ud
           + cm["k_pp"] @ u)
    b0 = car.params.half_contact_distance_m
    lz, lphi = lam[0::2], lam[1::2]
    lat_v, lat_r = car.lateral_force_matrices
    fy = lat_v @ xd + lat_r @ yd  # creep force on the wheels
    return (-0.5 * lz + lphi / (2 * b0), -0.5 * lz - lphi / (2 * b0), -fy[0::2], -fy[1::2],
            car.floor_rows @ xdd)


def car_groups(train: Train31) -> dict[Car31, list[int]]:
    """Indices of the cars sharing each distinct parameter set."""
    groups: dict[Car31, list[int]] = {}
    for k, car in enumerate(train.cars):
        groups.setdefault(car, []).append(k)
    return groups


def car_response(train: Train31, inputs: RailInputs, dt: float, beta: float, gamma: float
                 ) -> CarResponse:
    """Wheel forces and floor accelerations of every car driven by ``inputs`` from rest.

    Cars with equal parameters share one batched integration (batch axis last); with a
    shared input (car axis of length 1) they share one integration.
    """
    shared = inputs.u.shape[1] == 1
    n = inputs.u.shape[0]
    parts = [np.empty((n, train.n_cars, WHEELSETS_PER_CAR)) for _ in range(5)]
    for car, ks in car_groups(train).items():
        cols = [0] if shared else ks
        # DOF-major (8, n * batch): every matrix product below is one BLAS call
        u, ud, udd, yd = (np.moveaxis(a[:, cols], 2, 0).reshape(a.shape[2], -1) for a in (
            inputs.u, inputs.u_dot, inputs.u_ddot, inputs.y_dot))
        k_ip, c_ip, b_i = car.input_matrices
        force = -(k_ip @ u) - c_ip @ ud + b_i @ yd
        x, xd, xdd = integrate_car(car, force, n, dt, beta, gamma)
        values = car_outputs(car, u, ud, udd, yd, x, xd, xdd)
        for part, value in zip(parts, values, strict=True):
            # (4, n * batch) -> (n, batch, 4); broadcasts a shared result
            part[:, ks] = np.moveaxis(value.reshape(value.shape[0], n, -1), 0, -1)
    return CarResponse(*parts)


@dataclass(frozen=True)
class WheelForces:
    """Forces of every wheelset on the rails on the global grid, ``(n_steps, n_wheelsets)``
    (or at the on-bridge points, ``(n_on,)``: :func:`point_forces`)."""

    p_left: np.ndarray  #: wheel load, left rail [N]
    p_right: np.ndarray  #: wheel load, right rail [N]
    h_left: np.ndarray  #: lateral force on the left rail [N]
    h_right: np.ndarray  #: lateral force on the right rail [N]


def global_forces(response: CarResponse, layout: TimeLayout, p0: np.ndarray) -> WheelForces:
    """Map each car's window to the global grid and add the static wheel loads ``p0``."""
    n_cars = response.dp_left.shape[1]
    shape = (layout.n_steps, n_cars * WHEELSETS_PER_CAR)
    arrays = [np.zeros(shape) for _ in range(4)]
    for k in range(n_cars):
        cols = slice(k * WHEELSETS_PER_CAR, (k + 1) * WHEELSETS_PER_CAR)
        rows, loc = layout.car_rows(k)
        for arr, part in zip(arrays, (response.dp_left, response.dp_right, response.h_left,
                                      response.h_right), strict=True):
            arr[rows, cols] = part[loc, k]
    arrays[0] += p0[None, :]
    arrays[1] += p0[None, :]
    return WheelForces(*arrays)


def point_forces(response: CarResponse, layout: TimeLayout, paths: WheelPaths,
                 p0: np.ndarray) -> WheelForces:
    """The :func:`global_forces` at the on-bridge points of ``paths`` only: a
    :class:`WheelForces` of ``(n_on,)`` arrays (what the bridge and the residual need)."""
    n_cars = response.dp_left.shape[1]
    row = paths.step_index - layout.car_start_step[paths.wheel_index // WHEELSETS_PER_CAR]
    inside = (row >= 0) & (row < layout.n_local)
    flat = np.where(inside, row, 0) * (n_cars * WHEELSETS_PER_CAR) + paths.wheel_index

    def at(part: np.ndarray) -> np.ndarray:
        return np.where(inside, part.reshape(-1)[flat], 0.0)

    static = p0[paths.wheel_index]
    return WheelForces(static + at(response.dp_left), static + at(response.dp_right),
                       at(response.h_left), at(response.h_right))


def sample_track(config: PassageConfig, layout: TimeLayout) -> TrackIrregularity:
    """The irregularity sample covering every wheelset's path in its window."""
    return generate_irregularity(config.irregularity, float(layout.local_x_m.min()) - 1.0,
                                 float(layout.local_x_m.max()) + 1.0)


@dataclass(frozen=True)
class PassageSetup:
    """What both car31 solvers build before they integrate anything."""

    context: PassageContext
    train: Train31
    layout: TimeLayout
    track: TrackIrregularity
    paths: WheelPaths


def prepare_passage(context: PassageContext, stiffness_factor: float = 1.0) -> PassageSetup:
    """Train (stability checked), time layout, track sample and wheel paths of the passage.

    ``stiffness_factor`` multiplies every suspension stiffness.

    Raises
    ------
    VehicleInstabilityError
        If a linear car is unstable at the speed.
    """
    config, basis = context.config, context.basis
    v = config.speed_m_s
    train = Train31.from_config(config.train, v, stiffness_factor)
    for car in set(train.cars):
        check_stability(car.params, v)
    layout = time_layout(config, train, config.solver.dt_s, default_tail_s(basis))
    track = sample_track(config, layout)
    return PassageSetup(context, train, layout, track, wheel_paths(basis, layout.x_m))
