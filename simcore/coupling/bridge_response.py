r"""Bridge-side machinery shared by every train-bridge solver.

A solver (moving force, sprung mass, car31) needs the same steps on the bridge side:

1. :func:`select_basis` - the bridge's generalised coordinates: the lowest ``n_modes``
   mass-normalised modes (modal superposition) or every FE DOF (``n_modes=None``);
2. :func:`wheel_paths` - basis values (and x-slopes) at the wheels' moving contact points,
   kept only where a wheel is on the bridge;
3. :func:`generalized_force` - the generalised force of wheel forces at those points;
4. :func:`integrate_bridge` - the Newmark response of the bridge to that force;
5. :func:`rail_motion` - bridge motion at the wheels (what the vehicle sees);
6. :func:`observation_histories` - displacements and the filtered deck acceleration at the
   bridge's observation points, the mid-span of every span (:func:`observation_displacement` -
   the vertical displacement alone, for the iterations).

Signs follow :mod:`simcore.bridge`: vertical displacement and vertical forces downward
positive; a vertical force :math:`P` at lateral offset :math:`e` does virtual work
:math:`P (w + e \theta)`, a lateral force :math:`H` at height :math:`h` above the shear centre
:math:`H (v + h \theta)`, a torque :math:`T` about the girder axis :math:`T \theta`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import scipy.signal

from simcore.bridge import BridgeModel, PointShapes
from simcore.newmark import NewmarkResult, newmark_lti, newmark_modal
from simcore.result import ObservationHistories

logger = logging.getLogger(__name__)

#: Lowest upper edge of the deck-acceleration band [Hz] (EN 1990 A2, A2.4.4.2.1: 30 Hz).
MIN_BAND_HZ = 30.0
#: Order of the zero-phase Butterworth low-pass applied to accelerations.
FILTER_ORDER = 4
#: Filter cut-off over the band edge. ``sosfiltfilt`` of an order-n Butterworth has the gain
#: :math:`1 / (1 + (f/f_c)^{2n})`; at :math:`f_c = 1.6 f_{max}` and n = 4 a mode at the band
#: edge :math:`f_{max}` passes at 0.977 (>= 0.97 needs :math:`f_c >= 1.545 f_{max}`).
CUTOFF_OVER_BAND = 1.6


@dataclass(frozen=True)
class BridgeBasis:
    """Generalised coordinates of the bridge used by a solver.

    ``shapes`` maps the generalised coordinates to the free FE DOFs. For a modal basis the
    generalised mass is the identity, damping ``diag(2 zeta omega)`` and stiffness
    ``diag(omega^2)``; for the full FE basis they are the FE matrices.
    """

    bridge: BridgeModel
    shapes: np.ndarray  #: (n_free, n_basis)
    modal: bool
    omegas: np.ndarray  #: (n_basis,) modal circular frequencies [rad/s] (modal basis only)
    zetas: np.ndarray  #: (n_basis,) modal damping ratios [-] (modal basis only)
    band_hz: float  #: upper edge of the acceleration band, every mode below counts fully [Hz]
    cutoff_hz: float  #: cut-off of the acceleration low-pass filter [Hz]

    @property
    def size(self) -> int:
        """Number of generalised coordinates."""
        return int(self.shapes.shape[1])

    @cached_property
    def element_table(self) -> np.ndarray:
        """:meth:`BridgeModel.element_table` of the basis, ``(n_elements, 10, n_basis)``."""
        return self.bridge.element_table(self.shapes)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Generalised (mass, damping, stiffness) matrices."""
        if self.modal:
            return (np.eye(self.size), np.diag(2 * self.zetas * self.omegas),
                    np.diag(self.omegas**2))
        return self.bridge.mass, self.bridge.damping, self.bridge.stiffness


def acceleration_band_hz(bridge: BridgeModel) -> float:
    r"""Upper edge of the deck-acceleration band [Hz] (EN 1990 A2, A2.4.4.2.1; DESIGN.md 4).

    .. math:: f_{max} = \max(30\,\mathrm{Hz},\ 1.5 f_1,\ f_3)

    with :math:`f_1, f_3` the first and third vertical bending frequencies. Every mode up to
    :math:`f_{max}` must count fully in the deck acceleration.
    """
    modes = bridge.all_modes
    vertical = modes.frequencies_hz[np.array(modes.kinds) == "vertical"]
    f3 = float(vertical[2]) if vertical.size >= 3 else float(vertical[-1])
    return max(MIN_BAND_HZ, 1.5 * float(vertical[0]), f3)


def acceleration_cutoff_hz(bridge: BridgeModel) -> float:
    """Cut-off of the acceleration low-pass filter [Hz]: :data:`CUTOFF_OVER_BAND` times
    :func:`acceleration_band_hz`, so that the band passes at a gain >= 0.977 (66.4 Hz band,
    106.2 Hz cut-off for the default bridge)."""
    return CUTOFF_OVER_BAND * acceleration_band_hz(bridge)


def select_basis(bridge: BridgeModel, n_modes: int | None) -> BridgeBasis:
    """The lowest ``n_modes`` modes, or every free FE DOF for ``None``.

    Logs a warning when a mode below the acceleration filter cut-off is left out, since the
    filter would pass it (at >= 0.5). The default 12 modes of the default bridge reach
    101.6 Hz; the first one left out is at 112.4 Hz, above the 106.2 Hz cut-off.
    """
    band = acceleration_band_hz(bridge)
    cutoff = CUTOFF_OVER_BAND * band
    if n_modes is None:
        n = bridge.free_dofs.size
        return BridgeBasis(bridge, np.eye(n), False, np.zeros(0), np.zeros(0), band, cutoff)
    needed = int(np.count_nonzero(bridge.all_modes.frequencies_hz <= cutoff))
    modes = bridge.modes(n_modes)
    if modes.frequencies_hz.size < needed:
        logger.warning(
            "%d modes kept (up to %.1f Hz), but %d lie below the acceleration filter cut-off "
            "%.1f Hz: the filtered deck acceleration misses part of its band",
            modes.frequencies_hz.size, modes.frequencies_hz[-1], needed, cutoff)
    return BridgeBasis(bridge, modes.shapes, True, modes.omegas, modes.damping_ratios, band,
                       cutoff)


@dataclass(frozen=True)
class WheelPaths:
    """Basis values at the wheels' contact points, only where a wheel is on the bridge.

    ``step_index`` and ``wheel_index`` (both ``(n_on,)``) locate each on-bridge point in the
    ``(n_steps, n_wheels)`` grid; the arrays of ``shapes`` and :attr:`slopes` are
    ``(n_on, n_basis)``.
    """

    basis: BridgeBasis
    x_m: np.ndarray  #: (n_steps, n_wheels) positions along the girder [m]
    on: np.ndarray  #: (n_steps, n_wheels) bool, wheel on the bridge
    step_index: np.ndarray
    wheel_index: np.ndarray
    shapes: PointShapes  #: w, w_xx, v, theta per unit generalised coordinate

    @cached_property
    def flat_index(self) -> np.ndarray:
        """Flat indices of the on-bridge points in the ``(n_steps, n_wheels)`` grid."""
        return self.step_index * self.on.shape[1] + self.wheel_index

    def grid(self, values: np.ndarray) -> np.ndarray:
        """An ``(n_on,)`` array of on-bridge values on the ``(n_steps, n_wheels)`` grid,
        zero off the bridge."""
        out = np.zeros(self.on.size)
        out[self.flat_index] = values
        return out.reshape(self.on.shape)

    @cached_property
    def slopes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact x-derivatives (dw/dx, dv/dx, dtheta/dx) at the on-bridge points [1/m]."""
        return self.basis.bridge.slopes_at(self.x_m.reshape(-1)[self.flat_index],
                                           self.basis.element_table)


def wheel_paths(basis: BridgeBasis, x_m: np.ndarray) -> WheelPaths:
    """Interpolate the basis at wheel positions ``x_m`` (n_steps, n_wheels) [m]."""
    x = np.asarray(x_m, dtype=float)
    if x.ndim != 2:
        raise ValueError(f"x_m must be (n_steps, n_wheels), got shape {x.shape}")
    on = basis.bridge.on_bridge(x)
    step_index, wheel_index = np.nonzero(on)
    shapes = basis.bridge.fields_at(x[on], basis.shapes, basis.element_table)
    return WheelPaths(basis, x, on, step_index, wheel_index, shapes)


def _on(paths: WheelPaths, values: np.ndarray, name: str) -> np.ndarray:
    """Values of a ``(n_steps, n_wheels)`` array at the on-bridge points (an ``(n_on,)``
    array is taken as those values already)."""
    arr = np.asarray(values, dtype=float)
    if arr.shape == paths.step_index.shape:
        return arr
    if arr.shape != paths.on.shape:
        raise ValueError(f"{name} has shape {arr.shape}, expected {paths.on.shape} or "
                         f"{paths.step_index.shape}")
    return arr.reshape(-1)[paths.flat_index]


def _per_wheel(paths: WheelPaths, values: np.ndarray | float, name: str) -> np.ndarray:
    """A scalar or ``(n_wheels,)`` value at the on-bridge points."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 0:
        return np.full(paths.wheel_index.shape, float(arr))
    if arr.shape != paths.on.shape[1:]:
        raise ValueError(f"{name} has shape {arr.shape}, expected ({paths.on.shape[1]},)")
    return arr[paths.wheel_index]


def generalized_force(
    basis: BridgeBasis,
    paths: WheelPaths,
    vertical_n: np.ndarray | None = None,
    lateral_n: np.ndarray | None = None,
    torque_n_m: np.ndarray | None = None,
    *,
    eccentricity_m: np.ndarray | float = 0.0,
    rail_height_m: float = 0.0,
) -> np.ndarray:
    r"""Generalised force history of wheel forces, shape ``(n_steps, n_basis)``.

    .. math::

        Q(t) = \sum_j P_j (\phi_w + e_j \phi_\theta) + H_j (\phi_v + h \phi_\theta)
               + T_j \phi_\theta \quad \text{at } x_j(t)

    Parameters
    ----------
    vertical_n, lateral_n, torque_n_m : (n_steps, n_wheels) arrays, optional
        Downward force [N], lateral force (along +v) [N] and torque about the girder axis
        (along +theta) [N m] of each wheel on the bridge; values off the bridge are ignored.
        ``(n_on,)`` arrays are the values at the on-bridge points of ``paths``.
    eccentricity_m : float or (n_wheels,) array
        Lateral offset of each wheel's vertical force from the girder axis [m].
    rail_height_m : float
        Height of the lateral force above the shear centre [m].
    """
    s = paths.shapes
    contrib = np.zeros_like(s.w)
    torsion = np.zeros(s.w.shape[0])  # coefficient of phi_theta at every point
    if vertical_n is not None:
        p = _on(paths, vertical_n, "vertical_n")
        contrib += p[:, None] * s.w
        torsion += p * _per_wheel(paths, eccentricity_m, "eccentricity_m")
    if lateral_n is not None:
        h = _on(paths, lateral_n, "lateral_n")
        contrib += h[:, None] * s.v
        torsion += rail_height_m * h
    if torque_n_m is not None:
        torsion += _on(paths, torque_n_m, "torque_n_m")
    contrib += torsion[:, None] * s.theta
    out = np.zeros((paths.on.shape[0], basis.size))
    if contrib.shape[0]:
        # np.nonzero is step-major: each step's points are contiguous, so sum segments
        first = np.flatnonzero(np.diff(paths.step_index, prepend=-1))
        out[paths.step_index[first]] = np.add.reduceat(contrib, first, axis=0)
    return out


def integrate_bridge(
    basis: BridgeBasis, force: np.ndarray, dt: float, *, beta: float = 0.25, gamma: float = 0.5
) -> NewmarkResult:
    """Newmark response of the bridge (at rest at t = 0) to a generalised force history."""
    if basis.modal:
        return newmark_modal(basis.omegas, basis.zetas, force, dt, beta=beta, gamma=gamma)
    m, c, k = basis.matrices()
    return newmark_lti(m, c, k, force, dt, beta=beta, gamma=gamma)


@dataclass(frozen=True)
class RailMotion:
    """Bridge motion at the wheels, ``(n_on,)`` arrays at the on-bridge points of
    :class:`WheelPaths`.

    Time derivatives are total (moving point): :math:`\\dot r = \\phi \\dot q + V \\phi' q`,
    :math:`\\ddot r = \\phi \\ddot q + 2 V \\phi' \\dot q + V^2 \\phi'' q`
    (:math:`\\phi_\\theta'' = 0` inside the linear torsion elements).
    """

    vertical_m: np.ndarray  #: w + e theta, downward positive
    vertical_velocity_m_s: np.ndarray
    vertical_acceleration_m_s2: np.ndarray
    lateral_m: np.ndarray  #: v + h theta
    lateral_velocity_m_s: np.ndarray
    torsion_rad: np.ndarray
    torsion_velocity_rad_s: np.ndarray
    torsion_acceleration_rad_s2: np.ndarray


def rail_motion(
    paths: WheelPaths,
    response: NewmarkResult,
    speed_m_s: float,
    *,
    eccentricity_m: np.ndarray | float = 0.0,
    rail_height_m: float = 0.0,
) -> RailMotion:
    """Displacement, velocity (and vertical, torsion acceleration) of the track at the
    on-bridge points of ``paths`` (:meth:`WheelPaths.grid` puts them on the grid)."""
    i = paths.step_index
    q, qd, qdd = response.displacement[i], response.velocity[i], response.acceleration[i]
    s = paths.shapes
    w_x, v_x, theta_x = paths.slopes
    e = _per_wheel(paths, eccentricity_m, "eccentricity_m")

    def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.einsum("ik,ik->i", a, b)

    th, th_d = dot(s.theta, q), dot(s.theta, qd) + speed_m_s * dot(theta_x, q)
    th_dd = dot(s.theta, qdd) + 2 * speed_m_s * dot(theta_x, qd)
    w = dot(s.w, q) + e * th
    w_d = dot(s.w, qd) + speed_m_s * dot(w_x, q) + e * th_d
    w_dd = (dot(s.w, qdd) + 2 * speed_m_s * dot(w_x, qd)
            + speed_m_s**2 * dot(s.w_xx, q) + e * th_dd)
    lat = dot(s.v, q) + rail_height_m * th
    lat_d = dot(s.v, qd) + speed_m_s * dot(v_x, q) + rail_height_m * th_d
    return RailMotion(w, w_d, w_dd, lat, lat_d, th, th_d, th_dd)


def lowpass(signal: np.ndarray, dt: float, cutoff_hz: float, *, order: int = FILTER_ORDER
            ) -> np.ndarray:
    """Zero-phase Butterworth low-pass (``sosfiltfilt``) along axis 0.

    ``cutoff_hz`` [Hz] is the design (-3 dB) cut-off of the order-``order`` Butterworth; run
    forward and backward, its gain is :math:`1 / (1 + (f/f_c)^{2n})`, 0.5 at the cut-off.

    Returns the signal unchanged when the cut-off is at or above the Nyquist frequency, or the
    signal is too short to filter.
    """
    nyquist = 0.5 / dt
    x = np.asarray(signal, dtype=float)
    n_sections = (order + 1) // 2
    if cutoff_hz >= nyquist or x.shape[0] <= 3 * (2 * n_sections + 1):  # sosfiltfilt padlen
        logger.warning("low-pass at %.1f Hz skipped (Nyquist %.1f Hz, %d samples)",
                       cutoff_hz, nyquist, x.shape[0])
        return x.copy()
    # time last and contiguous: sosfiltfilt works on that layout (along axis 0 it copies the
    # transposed data several times); every column is filtered on its own either way
    by_column = np.ascontiguousarray(np.moveaxis(x, 0, -1))
    sos = _butter_sos(order, cutoff_hz / nyquist).copy()
    return np.moveaxis(scipy.signal.sosfiltfilt(sos, by_column, axis=-1), -1, 0)


#: Decay (e-folds) of a low-pass filter's start-up transient counted as gone: e^-30 ~ 1e-13.
SETTLE_E_FOLDS = 30.0


def settle_steps(dt: float, cutoff_hz: float, *, order: int = FILTER_ORDER) -> int:
    r"""Steps after which the start-up transient of :func:`lowpass` has decayed by
    e^-:data:`SETTLE_E_FOLDS`: its slowest pole decays at :math:`2 \pi f_c \sin(\pi / 2n)`
    [1/s] (Butterworth of order n), so filtering a record from that many steps before the
    values wanted gives them as the whole record would, to ~1e-13 relative."""
    rate = 2.0 * np.pi * cutoff_hz * np.sin(np.pi / (2 * order))
    return int(np.ceil(SETTLE_E_FOLDS / rate / dt))


@lru_cache(maxsize=64)
def _butter_sos(order: int, wn: float) -> np.ndarray:
    """Second-order sections of the Butterworth low-pass (the design costs more than a
    short filter run, and a passage filters with the same few designs); callers copy it."""
    return scipy.signal.butter(order, wn, output="sos")


def observation_displacement(basis: BridgeBasis, response: NewmarkResult) -> np.ndarray:
    """Vertical displacement of the girder axis at the observation points [m],
    ``(n_steps, n_points)`` (the ``displacement_m`` of :func:`observation_histories`, without
    its other histories)."""
    return response.displacement @ (basis.bridge.observation_rows().w @ basis.shapes).T


def observation_histories(
    basis: BridgeBasis, response: NewmarkResult, *, eccentricity_m: float
) -> ObservationHistories:
    """Vertical (axis and under the track), lateral displacement and deck acceleration at every
    observation point (the mid-span of every span)."""
    bridge = basis.bridge
    rows = bridge.observation_rows()
    w_q = (rows.w @ basis.shapes).T  # (n_basis, n_points)
    v_q = (rows.v @ basis.shapes).T
    t_q = (rows.theta @ basis.shapes).T
    q = response.displacement
    w = q @ w_q
    acc = response.acceleration @ w_q
    points = bridge.observation_points
    return ObservationHistories(
        names=tuple(p.name for p in points),
        x_m=tuple(p.x_m for p in points),
        spans=tuple(p.span for p in points),
        displacement_m=w,
        displacement_under_track_m=w + eccentricity_m * (q @ t_q),
        lateral_displacement_m=q @ v_q,
        acceleration_m_s2=lowpass(acc, response.dt, basis.cutoff_hz),
        acceleration_raw_m_s2=acc,
    )
