"""Columns of a Monte-Carlo dataset, their units, and the default surrogate's features/outputs."""

from __future__ import annotations

from typing import get_args

from simcore.vocabulary import OutputName

#: The sampled inputs, in the order the surrogate uses them.
PARAMETER_COLUMNS: tuple[str, ...] = (
    "elastic_modulus_pa",
    "damping_ratio",
    "carbody_mass_kg",
    "speed_kmh",
)
#: Statistics of the irregularity sample (inputs of the paper's 10-10-1 networks).
IRREGULARITY_COLUMNS: tuple[str, ...] = (
    "irregularity_vertical_mean_m",
    "irregularity_vertical_std_m",
    "irregularity_lateral_mean_m",
    "irregularity_lateral_std_m",
    "irregularity_torsional_mean_rad",
    "irregularity_torsional_std_rad",
)
#: Passage responses of ``PassageResult.summary()``; the vehicle ones exist for ``car31`` only.
RESPONSE_COLUMNS: tuple[str, ...] = (
    "max_midspan_displacement_m",
    "max_midspan_lateral_displacement_m",
    "max_deck_acceleration_m_s2",
    "max_derailment_coefficient",
    "max_wheel_unloading_rate",
    "max_carbody_vertical_acceleration_m_s2",
    "max_carbody_lateral_acceleration_m_s2",
)
#: Solver diagnostics kept per sample. ``wheel_lift_off`` (0/1, empty for moving-force trains)
#: flags a negative wheel load (``min_wheel_load_n`` < 0): the linear wheel-rail contact is
#: invalid there, but the sample stays ``ok`` (usable for training) and campaigns count it.
DIAGNOSTIC_COLUMNS: tuple[str, ...] = ("converged", "iterations", "wheel_lift_off",
                                       "min_wheel_load_n")
#: Every dataset starts with these columns; further summary keys follow, then ``error``.
BASE_COLUMNS: tuple[str, ...] = (
    "sample_id",
    "status",
    *PARAMETER_COLUMNS,
    "irregularity_seed",
    *IRREGULARITY_COLUMNS,
    *RESPONSE_COLUMNS,
    *DIAGNOSTIC_COLUMNS,
)
ERROR_COLUMN = "error"
#: Summary keys never stored per row (``wall_time_s`` would make reruns differ; see the sidecar).
EXCLUDED_SUMMARY_KEYS: frozenset[str] = frozenset({"wall_time_s"})

#: Outputs of the default surrogate, in card order.
DEFAULT_OUTPUTS: tuple[str, ...] = get_args(OutputName)
#: Features of the default surrogate (the paper's 4-10-1 input set).
DEFAULT_FEATURES: tuple[str, ...] = PARAMETER_COLUMNS

#: The paper's three input sets (Table 4).
INPUT_SETS: dict[str, tuple[str, ...]] = {
    "10": (*IRREGULARITY_COLUMNS, *PARAMETER_COLUMNS),
    "4": PARAMETER_COLUMNS,
    "3": ("elastic_modulus_pa", "damping_ratio", "speed_kmh"),
}

UNITS: dict[str, str] = {
    "elastic_modulus_pa": "Pa",
    "damping_ratio": "1",
    "carbody_mass_kg": "kg",
    "speed_kmh": "km/h",
    "irregularity_seed": "1",
    "irregularity_vertical_mean_m": "m",
    "irregularity_vertical_std_m": "m",
    "irregularity_lateral_mean_m": "m",
    "irregularity_lateral_std_m": "m",
    "irregularity_torsional_mean_rad": "rad",
    "irregularity_torsional_std_rad": "rad",
    "max_midspan_displacement_m": "m",
    "max_midspan_lateral_displacement_m": "m",
    "max_deck_acceleration_m_s2": "m/s^2",
    "max_derailment_coefficient": "1",
    "max_wheel_unloading_rate": "1",
    "max_carbody_vertical_acceleration_m_s2": "m/s^2",
    "max_carbody_lateral_acceleration_m_s2": "m/s^2",
    "iterations": "1",
    "wheel_lift_off": "1",
    "min_wheel_load_n": "N",
}
