r"""Passage indices and result parts of the car31 train (DESIGN.md section 4).

Indices, maxima over the wheels while they are on the bridge:

.. math::

    \frac{\Delta P}{P} = \frac{P_0 - P}{P_0}, \qquad \frac{Q}{P} = \frac{|H|}{P}

with :math:`P` the wheel load and :math:`H` the lateral wheel-rail force of the same wheel;
car-body accelerations on the floor above each bogie centre, zero-phase low-pass filtered like
the deck acceleration (band 0 - ``band_hz`` counted fully, filter cut-off ``cutoff_hz``; see
:mod:`simcore.coupling.bridge_response`), maxima while any wheelset of the car is on the
bridge. dP/P and Q/P use wheel forces low-passed at
``solver.wheel_force_cutoff_hz`` (EN 14363: 20 Hz); the raw maxima are reported alongside.
"""

from __future__ import annotations

import logging

import numpy as np

from simcore.coupling.bridge_response import lowpass, settle_steps
from simcore.coupling.car31_system import CarResponse, PassageSetup, global_forces
from simcore.result import VehicleOutput
from simcore.vehicle.train import WHEELSETS_PER_CAR

logger = logging.getLogger(__name__)


def _wheel_indices(p: tuple[np.ndarray, np.ndarray], h: tuple[np.ndarray, np.ndarray],
                   on: np.ndarray, p0: np.ndarray) -> tuple[float, float]:
    """(max dP/P, max Q/P) over the wheels while they are on the bridge.

    ``p`` and ``h`` are the (left, right) wheel loads and lateral forces ``(n, n_cars, 4)``,
    ``on`` broadcasts against them, ``p0`` the static wheel loads ``(n_cars, 4)``.
    """
    unloading = max(float(np.max(np.where(on, (p0 - pk) / p0, -np.inf))) for pk in p)
    derail = max(float(np.max(np.where(on, np.abs(hk) / pk, 0.0)))
                 for hk, pk in zip(h, p, strict=True))
    return unloading, derail


def vehicle_indices(vehicle: CarResponse, setup: PassageSetup) -> dict[str, float]:
    """Wheel unloading rate, derailment coefficient and car-body accelerations.

    Evaluated on every car's own window (approach, bridge, run-out), so the zero-phase filters
    see no edge of the bridge grid; each filter runs from :func:`settle_steps` before the
    first on-bridge step (or the window start) to the window end, which gives the on-bridge
    values of the whole window's filter to ~1e-13. dP/P and Q/P use the wheel forces
    low-passed at ``solver.wheel_force_cutoff_hz`` (raw values alongside), the car-body
    accelerations the deck acceleration's filter (``basis.cutoff_hz``).
    """
    layout, basis = setup.layout, setup.context.basis
    cutoff_hz = basis.cutoff_hz
    wheel_force_cutoff_hz = setup.context.config.solver.wheel_force_cutoff_hz
    p0_cars = setup.train.static_wheel_loads_n.reshape(-1, WHEELSETS_PER_CAR)
    on_local = basis.bridge.on_bridge(layout.local_x_m)
    # the maxima only look at the steps with a wheelset on the bridge (the filters see all)
    rows = np.flatnonzero(on_local.any(axis=1))
    at = slice(rows[0], rows[-1] + 1) if rows.size else slice(0, layout.n_local)
    on = on_local[at, None, :]
    raw_p = (p0_cars + vehicle.dp_left, p0_cars + vehicle.dp_right)
    raw_h = (vehicle.h_left, vehicle.h_right)
    raw_unloading, raw_derail = _wheel_indices((raw_p[0][at], raw_p[1][at]),
                                               (raw_h[0][at], raw_h[1][at]), on, p0_cars)

    def filtered_on_bridge(history: np.ndarray, cutoff: float) -> np.ndarray:
        """The on-bridge steps ``at`` of ``history`` low-passed at ``cutoff`` [Hz]."""
        start = max(0, at.start - settle_steps(layout.dt_s, cutoff))
        return lowpass(history[start:], layout.dt_s, cutoff)[at.start - start:at.stop - start]

    if wheel_force_cutoff_hz is None:
        unloading, derail = raw_unloading, raw_derail
    else:  # one filter run for the four force histories (columns are filtered independently)
        filtered = filtered_on_bridge(np.stack(raw_p + raw_h, axis=-1), wheel_force_cutoff_hz)
        p_left, p_right, h_left, h_right = np.moveaxis(filtered, -1, 0)
        unloading, derail = _wheel_indices((p_left, p_right), (h_left, h_right), on, p0_cars)
    floor = filtered_on_bridge(vehicle.floor, cutoff_hz)
    car_on = np.any(on[:, 0, :], axis=1)
    acc = np.where(car_on[:, None, None], np.abs(floor), 0.0)
    return {"max_wheel_unloading_rate": unloading,
            "max_derailment_coefficient": derail,
            "max_wheel_unloading_rate_unfiltered": raw_unloading,
            "max_derailment_coefficient_unfiltered": raw_derail,
            "max_carbody_vertical_acceleration_m_s2": float(acc[..., :2].max()),
            "max_carbody_lateral_acceleration_m_s2": float(acc[..., 2:].max()),
            "min_wheel_load_n": float(min(np.min(np.where(on, pk[at], np.inf))
                                          for pk in raw_p))}


def car31_info(setup: PassageSetup) -> dict[str, object]:
    """Model metadata of a car31 passage for ``PassageResult.solver_info``."""
    config, basis, train = setup.context.config, setup.context.basis, setup.train
    return {"model": "car31", "n_cars": train.n_cars, "wheelsets": WHEELSETS_PER_CAR
            * train.n_cars, "approach_length_m": config.train.approach_length_m,
            "carbody_acceleration_band_hz": [0.0, basis.band_hz],
            "carbody_acceleration_filter_cutoff_hz": basis.cutoff_hz,
            "wheel_force_band_hz": [0.0, config.solver.wheel_force_cutoff_hz],
            "creep_formulation": "paper eq. 5 (no sway-yaw coupling)"}


def vehicle_output(setup: PassageSetup, vehicle: CarResponse) -> VehicleOutput:
    """The car31 indices, irregularity statistics and wheel-force and car-body histories of a
    car31 passage."""
    indices = vehicle_indices(vehicle, setup)
    if indices["min_wheel_load_n"] < 0.0:
        logger.warning("a wheel load drops to %.3g N on the bridge: the wheel would lift off, "
                       "which the linear contact model (wheel follows the rail) ignores",
                       indices["min_wheel_load_n"])
    irregularity = setup.context.config.irregularity
    band = None
    if irregularity.spectrum != "none":
        band = (irregularity.min_wavelength_m, irregularity.max_wavelength_m)
    forces = global_forces(vehicle, setup.layout, setup.train.static_wheel_loads_n)
    return VehicleOutput(
        indices=indices, irregularity_statistics=setup.track.statistics(),
        irregularity_band_m=band, histories={
            "wheel_load_left_n": forces.p_left, "wheel_load_right_n": forces.p_right,
            "wheel_lateral_left_n": forces.h_left, "wheel_lateral_right_n": forces.h_right,
            "carbody_floor_acceleration_m_s2": vehicle.floor})
