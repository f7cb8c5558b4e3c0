"""Result of one passage: histories and summary indices (DESIGN.md section 3).

Every train model's solver builds the same frozen :class:`PassageResult`
(:func:`simcore.coupling.common.passage_result`); what a vehicle model adds, its indices,
irregularity statistics and extra histories (e.g. car-body accelerations), it returns as a
:class:`VehicleOutput`. Files and plots of a result: :mod:`simcore.result_files`.

The bridge is observed at the mid-span of every span (:class:`ObservationHistories`). The
``midspan_*`` histories are those of the governing point of each quantity, the one with the
largest maximum (:meth:`ObservationHistories.governing`), so their maxima are the maxima over
the spans; for a single span they are its mid-span's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from simcore.config import PassageConfig

#: Quantities of :class:`ObservationHistories` and how their maximum is taken: the signed
#: maximum (downward positive) for the vertical displacements, the largest magnitude otherwise.
OBSERVED: dict[str, bool] = {"displacement_m": False, "displacement_under_track_m": False,
                             "lateral_displacement_m": True, "acceleration_m_s2": True}


@dataclass(frozen=True)
class ObservationHistories:
    """Bridge histories at the observation points, arrays ``(n_steps, n_points)``.

    The points are the mid-spans, one per span, left to right (names ``midspan_1``, ...).
    """

    names: tuple[str, ...]
    x_m: tuple[float, ...]  #: position of every point along the girder [m]
    spans: tuple[int, ...]  #: span of every point, 1 for the leftmost
    displacement_m: np.ndarray  #: vertical, girder axis, downward positive
    displacement_under_track_m: np.ndarray  #: vertical under the loaded track (w + e theta)
    lateral_displacement_m: np.ndarray  #: lateral, girder axis
    acceleration_m_s2: np.ndarray  #: vertical deck acceleration, girder axis, low-pass filtered
    acceleration_raw_m_s2: np.ndarray  #: the same before filtering

    def maxima(self, quantity: str) -> np.ndarray:
        """``(n_points,)`` maximum of a quantity of :data:`OBSERVED` at every point."""
        values = getattr(self, quantity)
        return np.max(np.abs(values) if OBSERVED[quantity] else values, axis=0)

    def governing(self) -> dict[str, int]:
        """Index of the point with the largest maximum of every quantity of :data:`OBSERVED`
        (the first of equal ones)."""
        return {q: int(np.argmax(self.maxima(q))) for q in OBSERVED}


@dataclass(frozen=True)
class VehicleOutput:
    """What a vehicle model adds to a :class:`PassageResult`."""

    #: Vehicle indices, e.g. ``min_wheel_load_n`` [N] (see :attr:`PassageResult.vehicle_indices`).
    indices: dict[str, float] = field(default_factory=dict)
    #: Statistics of the track irregularity sample (``irregularity_*_{mean,std}``) [m, rad].
    irregularity_statistics: dict[str, float] = field(default_factory=dict)
    #: Wavelength band [m] of the irregularities applied, ``None`` for a smooth track.
    irregularity_band_m: tuple[float, float] | None = None
    #: Further named histories, ``(n_steps, ...)`` arrays on the passage's time grid.
    histories: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class PassageResult:
    """Histories and indices of one train passage.

    Histories are ``(n_steps,)`` arrays on ``time_s`` unless stated; vertical quantities are
    downward positive, all on the girder axis at mid-span unless named otherwise (on a
    continuous girder at the mid-span that governs each quantity, see :attr:`observations`).
    """

    config: PassageConfig
    time_s: np.ndarray
    midspan_displacement_m: np.ndarray  #: vertical, girder axis
    midspan_displacement_under_track_m: np.ndarray  #: vertical under the loaded track
    midspan_lateral_displacement_m: np.ndarray
    #: Vertical deck acceleration at mid-span, zero-phase low-pass filtered at ``cutoff_hz``.
    deck_acceleration_m_s2: np.ndarray
    #: Upper edge of the acceleration band [Hz]: every mode below passes the filter at >= 0.977.
    band_hz: float
    cutoff_hz: float  #: cut-off of the acceleration low-pass filter [Hz] (gain 0.5)
    converged: bool
    iterations: int
    wall_time_s: float
    #: Largest relative wheel-force change after each iteration (iterative solver).
    residuals: tuple[float, ...] = ()
    #: Mid-span vertical displacement of every iteration's bridge run (iterative solver).
    iteration_midspan_displacement_m: tuple[np.ndarray, ...] = ()
    #: Vertical wheel/axle forces on the bridge [N], (n_steps, n_wheels).
    wheel_forces_n: np.ndarray | None = None
    #: Bridge frequencies [Hz] of the basis used, by kind.
    frequencies_hz: dict[str, list[float]] = field(default_factory=dict)
    #: Solver details (basis, number of modes, Newmark path, dt).
    solver_info: dict[str, Any] = field(default_factory=dict)
    #: Vehicle indices: max_derailment_coefficient, max_wheel_unloading_rate, ... (car31),
    #: max_vehicle_acceleration_m_s2 (sprung mass), min_wheel_load_n [N] (both).
    vehicle_indices: dict[str, float] = field(default_factory=dict)
    #: irregularity_{vertical,lateral}_{mean,std}_m, irregularity_torsional_{mean,std}_rad.
    irregularity_statistics: dict[str, float] = field(default_factory=dict)
    #: Wavelength band [m] of the irregularities applied, ``None`` for a smooth track.
    irregularity_band_m: tuple[float, float] | None = None
    #: Further named histories (part of :meth:`histories`).
    extra_histories: dict[str, np.ndarray] = field(default_factory=dict)
    #: Histories at every observation point (the ``midspan_*`` ones are the governing columns).
    observations: ObservationHistories | None = None

    def summary(self) -> dict[str, Any]:
        """Indices of DESIGN.md section 3 as a JSON-serialisable dict.

        ``frequency_band_hz`` is the deck-acceleration band every mode of which counts fully
        (EN 1990 A2, up to :math:`f_{max}`); ``acceleration_filter_cutoff_hz`` the cut-off of
        the low-pass filter that defines it (docs/physics.md, "Mode cut-off"). With wheel
        loads (car31, sprung mass) ``wheel_lift_off`` flags a negative wheel load.

        A continuous girder adds the maxima at every span's mid-span k (1 for the leftmost),
        ``max_midspan_displacement_span_<k>_m``,
        ``max_midspan_displacement_under_track_span_<k>_m``,
        ``max_midspan_lateral_displacement_span_<k>_m`` and
        ``max_deck_acceleration_span_<k>_m_s2`` (scalars, so they become dataset columns), and
        the span that governs the displacement and the acceleration,
        ``governing_span_displacement`` and ``governing_span_acceleration``; the ``max_*``
        indices above are the maxima over the spans.
        """
        out: dict[str, Any] = {
            "train_model": self.config.train.model,
            "speed_kmh": self.config.speed_kmh,
            "max_midspan_displacement_m": float(np.max(self.midspan_displacement_m)),
            "max_midspan_displacement_under_track_m": float(
                np.max(self.midspan_displacement_under_track_m)),
            "max_midspan_lateral_displacement_m": float(
                np.max(np.abs(self.midspan_lateral_displacement_m))),
            "max_deck_acceleration_m_s2": float(np.max(np.abs(self.deck_acceleration_m_s2))),
            "frequency_band_hz": [0.0, float(self.band_hz)],
            "acceleration_filter_cutoff_hz": float(self.cutoff_hz),
            "irregularity_band_m": (None if self.irregularity_band_m is None
                                    else [float(b) for b in self.irregularity_band_m]),
            "converged": bool(self.converged),
            "iterations": int(self.iterations),
            "residuals": [float(r) for r in self.residuals],
            "wall_time_s": float(self.wall_time_s),
            "frequencies_hz": self.frequencies_hz,
            "solver": self.solver_info,
        }
        out.update({k: float(v) for k, v in self.vehicle_indices.items()})
        if "min_wheel_load_n" in self.vehicle_indices:
            out["wheel_lift_off"] = self.wheel_lift_off
        out.update({k: float(v) for k, v in self.irregularity_statistics.items()})
        out.update(self._span_summary())
        return out

    def _span_summary(self) -> dict[str, Any]:
        """Per-span maxima and governing spans of a continuous girder (empty for one span)."""
        obs = self.observations
        if obs is None or len(obs.names) < 2:
            return {}
        keys = {"displacement_m": "max_midspan_displacement_span_{}_m",
                "displacement_under_track_m": "max_midspan_displacement_under_track_span_{}_m",
                "lateral_displacement_m": "max_midspan_lateral_displacement_span_{}_m",
                "acceleration_m_s2": "max_deck_acceleration_span_{}_m_s2"}
        out: dict[str, Any] = {
            key.format(span): float(value)
            for q, key in keys.items()
            for span, value in zip(obs.spans, obs.maxima(q), strict=True)}
        governing = obs.governing()
        out["governing_span_displacement"] = obs.spans[governing["displacement_m"]]
        out["governing_span_acceleration"] = obs.spans[governing["acceleration_m_s2"]]
        return out

    @property
    def wheel_lift_off(self) -> bool:
        """Whether a wheel load on the bridge drops below zero (``min_wheel_load_n < 0``).

        The vehicle models keep every wheel on the rail (linear contact), so a negative load is
        where that assumption fails: the wheel would lift off. The maxima are still the linear
        model's answer, but the contact model is invalid there. ``False`` for train models
        without wheel loads (moving force).
        """
        return bool(self.vehicle_indices.get("min_wheel_load_n", 0.0) < 0.0)

    def histories(self) -> dict[str, np.ndarray]:
        """Every history by name (the arrays :func:`simcore.result_files.save_histories`
        writes).

        A continuous girder adds ``observation_displacement_m`` and
        ``observation_deck_acceleration_m_s2``, ``(n_steps, n_spans)``: every span's mid-span.
        """
        out = {
            "time_s": self.time_s,
            "midspan_displacement_m": self.midspan_displacement_m,
            "midspan_displacement_under_track_m": self.midspan_displacement_under_track_m,
            "midspan_lateral_displacement_m": self.midspan_lateral_displacement_m,
            "deck_acceleration_m_s2": self.deck_acceleration_m_s2,
        }
        if self.wheel_forces_n is not None:
            out["wheel_forces_n"] = self.wheel_forces_n
        if self.iteration_midspan_displacement_m:
            out["iteration_midspan_displacement_m"] = np.stack(
                self.iteration_midspan_displacement_m)
        if self.observations is not None and len(self.observations.names) > 1:
            out["observation_displacement_m"] = self.observations.displacement_m
            out["observation_deck_acceleration_m_s2"] = self.observations.acceleration_m_s2
        out.update(self.extra_histories)
        return out
