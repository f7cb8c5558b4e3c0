"""Pieces every passage solver shares: the :class:`PassageContext`, the time grid and the
:class:`PassageResult` builder."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import BridgeBasis, observation_histories, select_basis
from simcore.newmark import NewmarkResult
from simcore.result import PassageResult, VehicleOutput


@dataclass(frozen=True)
class PassageContext:
    """What every part of one passage shares: its configuration, the bridge's generalised
    coordinates and when it started."""

    config: PassageConfig
    basis: BridgeBasis
    start_s: float  #: ``time.perf_counter()`` at the start of the passage [s]

    @classmethod
    def build(cls, config: PassageConfig, bridge: BridgeModel | None = None
              ) -> PassageContext:
        """The context of a passage starting now; ``bridge`` is a prebuilt bridge for
        ``config.bridge`` (built if omitted)."""
        start = time.perf_counter()
        basis = select_basis(bridge or BridgeModel(config.bridge), config.solver.n_modes)
        return cls(config, basis, start)


def passage_time_s(
    length_m: float, speed_m_s: float, train_length_m: float, dt: float, *, tail_s: float
) -> np.ndarray:
    """Time points [s] from the first axle entering until ``tail_s`` after the last one left.

    ``length_m`` is the girder's length (the sum of its spans) [m]. The grid is ``n * dt``;
    its last point is at or just after ``(length + train_length) / speed + tail_s``.
    """
    duration = (length_m + train_length_m) / speed_m_s + tail_s
    return np.arange(int(np.ceil(duration / dt)) + 1) * dt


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


def passage_result(
    context: PassageContext,
    response: NewmarkResult,
    vehicle: VehicleOutput,
    *,
    time_s: np.ndarray,
    wheel_forces_n: np.ndarray,
    iterations: int,
    residuals: tuple[float, ...] = (),
    iteration_histories: tuple[np.ndarray, ...] = (),
    solver_info: dict[str, object],
) -> PassageResult:
    """The converged :class:`PassageResult`: the bridge histories of ``response`` and what the
    vehicle model adds; ``wall_time_s`` runs from ``context.start_s`` until now.

    ``iteration_histories`` are the :func:`observation_displacement` of every bridge run,
    ``(n_steps, n_points)``; the result keeps the column of the point that governs the final
    displacement, like its ``midspan_*`` histories (each the column of its governing point).
    ``solver_info`` is added to the basis metadata (:func:`basis_info`).
    """
    config, basis = context.config, context.basis
    obs = observation_histories(basis, response,
                                eccentricity_m=config.bridge.track_eccentricity_m)
    at = obs.governing()
    info = basis_info(basis, response)
    info.update(solver_info)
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
        converged=True,
        iterations=iterations,
        wall_time_s=time.perf_counter() - context.start_s,
        residuals=residuals,
        iteration_midspan_displacement_m=tuple(run[:, at["displacement_m"]]
                                               for run in iteration_histories),
        wheel_forces_n=wheel_forces_n,
        frequencies_hz=frequencies_by_kind(basis),
        solver_info=info,
        vehicle_indices=vehicle.indices,
        irregularity_statistics=vehicle.irregularity_statistics,
        irregularity_band_m=vehicle.irregularity_band_m,
        extra_histories=vehicle.histories,
        observations=obs,
    )
