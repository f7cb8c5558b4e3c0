"""Fixed vocabularies of simcore, as ``Literal`` aliases in one place."""

from typing import Literal

TrainModel = Literal["car31", "sprung_mass", "moving_force"]
IrregularitySpectrum = Literal["german_low", "german_high", "none"]
SolverMethod = Literal["iterative", "coupled"]
ModeKind = Literal["vertical", "lateral", "torsional"]
#: Surrogate inputs app can fill from a passage request (the model card's feature names).
FeatureName = Literal["elastic_modulus_pa", "damping_ratio", "carbody_mass_kg", "speed_kmh"]
#: Surrogate outputs with a code limit attached, in card order (the model card's output names).
OutputName = Literal[
    "max_midspan_displacement_m",
    "max_deck_acceleration_m_s2",
    "max_wheel_unloading_rate",
    "max_derailment_coefficient",
    "max_carbody_vertical_acceleration_m_s2",
    "max_carbody_lateral_acceleration_m_s2",
]
