"""Pieces every passage solver shares: the time grid, the convergence measure of the staggered
iteration and the :class:`PassageResult` builder."""

from __future__ import annotations

import numpy as np

from simcore.config import PassageConfig
from simcore.coupling.bridge_response import BridgeBasis, observation_histories
from simcore.newmark import NewmarkResult
from simcore.result import PassageResult


def passage_time_s(
    length_m: float, speed_m_s: float, train_length_m: float, dt: float, *, tail_s: float
) -> np.ndarray:
    """Time points [s] from the first axle entering until ``tail_s`` after the last one left.

    ``length_m`` is the girder's length (the sum of its spans) [m]. The grid is ``n * dt``;
    its last point is at or just after ``(length + train_length) / speed + tail_s``.
    """
    duration = (length_m + train_length_m) / speed_m_s + tail_s
    return np.arange(int(np.ceil(duration / dt)) + 1) * dt


#: Floor of the dynamic force scale in :func:`dynamic_force_change`, as a fraction of the static
#: load: a channel whose dynamic part stays below it (137 N on a 137 kN axle) is near-static and
#: converged once it changes by less than ``tolerance`` times the floor (1.4 N at 1 %).
DYNAMIC_FORCE_FLOOR = 1.0e-3


def dynamic_force_change(
    new: np.ndarray, old: np.ndarray, static: np.ndarray | float, on: np.ndarray,
    floor: np.ndarray | float,
) -> float:
    r"""Convergence measure of the staggered iteration: the largest relative change of the
    dynamic part of any force channel.

    .. math::

        r = \max_c \frac{\max_t |F^{(i)}_c - F^{(i-1)}_c|}
                         {\max(\max_t |F^{(i)}_c - F^{static}_c|,\ F^{floor}_c)}

    with maxima over the times ``on`` (channel on the bridge). Scaling by the dynamic part
    rather than the total force makes the tolerance a relative accuracy of the dynamic forces;
    scaled by the total (mostly static weight), a 1 % tolerance stopped the VBI-2D sprung mass
    after one bridge run. The floor keeps a channel whose dynamic part is nearly
    zero (smooth track, crawling speed, a load zero by symmetry) from dividing by zero.

    Parameters
    ----------
    new, old : (n_channels, n_steps, n_wheels) or (n_steps, n_wheels) arrays
        Forces of this and the previous iteration [N or N m].
    static : float or array broadcasting against ``new``
        Static value of every channel [N or N m].
    on : (n_steps, n_wheels) bool array
        Where each wheel is on the bridge.
    floor : float or array broadcasting against the per-channel maxima ``new.max(axis=-2)``
        Absolute floor of the dynamic scale [N or N m].

    Returns
    -------
    float
        :math:`r` [-]; 0 when no wheel is on the bridge.
    """
    if not on.any():
        return 0.0
    wheel, step = np.nonzero(on.T)
    return dynamic_force_change_at_points(
        new[..., step, wheel], old[..., step, wheel],
        np.broadcast_to(static, new.shape)[..., step, wheel], wheel,
        np.broadcast_to(floor, new.shape[:-2] + on.shape[-1:])[..., wheel])


def dynamic_force_change_at_points(
    new: np.ndarray, old: np.ndarray, static: np.ndarray, wheel: np.ndarray, floor: np.ndarray,
) -> float:
    """:func:`dynamic_force_change` from the values at the on-bridge points only.

    Parameters
    ----------
    new, old, static, floor : (..., n_points) arrays
        Forces of this and the previous iteration, their static values and floors at every
        point where a wheel is on the bridge [N or N m].
    wheel : (n_points,) int array
        The wheel of every point; the maxima run over each wheel's points.
    """
    if wheel.size == 0:
        return 0.0
    order = np.argsort(wheel, kind="stable")
    first = np.flatnonzero(np.diff(wheel[order], prepend=-1))

    def peak(a: np.ndarray) -> np.ndarray:
        return np.maximum.reduceat(np.abs(a[..., order]), first, axis=-1)

    change = peak(new - old)
    dynamic = peak(new - static)
    return float(np.max(change / np.maximum(dynamic, floor[..., order][..., first])))


def default_tail_s(basis: BridgeBasis) -> float:
    """Free-vibration time kept after the last axle leaves: one first-vertical period [s]."""
    modes = basis.bridge.all_modes
    return 1.0 / float(modes.frequencies_hz[modes.kinds.index("vertical")])


def basis_info(basis: BridgeBasis, response: NewmarkResult) -> dict[str, object]:
    """Solver metadata: which basis, how many coordinates, what Newmark did."""
    info: dict[str, object] = {"basis": "modal" if basis.modal else "full_fe",
                               "n_coordinates": basis.size}
    if basis.modal:
        info["highest_mode_hz"] = float(basis.omegas[-1] / (2 * np.pi))
    info["newmark"] = response.describe()
    return info


def frequencies_by_kind(basis: BridgeBasis) -> dict[str, list[float]]:
    """Frequencies [Hz] of the modes in the basis (every FE mode for the full basis)."""
    modes = basis.bridge.modes(basis.size if basis.modal else None)
    return modes.by_kind()


def bridge_result(
    config: PassageConfig,
    basis: BridgeBasis,
    response: NewmarkResult,
    time_s: np.ndarray,
    *,
    converged: bool,
    iterations: int,
    wall_time_s: float,
    residuals: tuple[float, ...] = (),
    iteration_histories: tuple[np.ndarray, ...] = (),
    wheel_forces_n: np.ndarray | None = None,
    solver_info: dict[str, object] | None = None,
) -> PassageResult:
    """A :class:`PassageResult` with the bridge histories of ``response`` filled in.

    ``iteration_histories`` are the :func:`observation_displacement` of every bridge run,
    ``(n_steps, n_points)``; the result keeps the column of the point that governs the final
    displacement, like its ``midspan_*`` histories (each the column of its governing point).
    """
    obs = observation_histories(basis, response,
                                eccentricity_m=config.bridge.track_eccentricity_m)
    at = obs.governing()
    info = basis_info(basis, response)
    info.update(solver_info or {})
    return PassageResult(
        config=config,
        time_s=time_s,
        midspan_displacement_m=obs.displacement_m[:, at["displacement_m"]],
        midspan_displacement_under_track_m=obs.displacement_under_track_m[
            :, at["displacement_under_track_m"]],
        midspan_lateral_displacement_m=obs.lateral_displacement_m[:, at["lateral_displacement_m"]],
        deck_acceleration_m_s2=obs.acceleration_m_s2[:, at["acceleration_m_s2"]],
        band_hz=basis.band_hz,
        cutoff_hz=basis.cutoff_hz,
        converged=converged,
        iterations=iterations,
        wall_time_s=wall_time_s,
        residuals=residuals,
        iteration_midspan_displacement_m=tuple(run[:, at["displacement_m"]]
                                               for run in iteration_histories),
        wheel_forces_n=wheel_forces_n,
        frequencies_hz=frequencies_by_kind(basis),
        solver_info=info,
        observations=obs,
    )
