"""Fixed vocabularies of the service (feature, output, reference and verdict names).

Feature, output and reference names equal the ``Literal`` aliases of simcore's model card
(``simcore/surrogate/card.py``); ``tests/app/test_card_schema.py`` checks both sides agree.
"""

from __future__ import annotations

from typing import Literal, get_args

#: Surrogate feature names the service can fill from a passage request.
FeatureName = Literal["elastic_modulus_pa", "damping_ratio", "carbody_mass_kg", "speed_kmh"]
FEATURE_NAMES: tuple[str, ...] = get_args(FeatureName)
KNOWN_FEATURES: frozenset[str] = frozenset(FEATURE_NAMES)

#: Surrogate outputs with a code limit attached (docs/model_artifact.md).
OutputName = Literal[
    "max_midspan_displacement_m",
    "max_deck_acceleration_m_s2",
    "max_wheel_unloading_rate",
    "max_derailment_coefficient",
    "max_carbody_vertical_acceleration_m_s2",
    "max_carbody_lateral_acceleration_m_s2",
]
#: The outputs in their fixed order (stored passage columns and criterion codes, CSV
#: columns); a new output is appended, never inserted.
OUTPUT_NAMES: tuple[str, ...] = get_args(OutputName)
KNOWN_OUTPUTS: frozenset[str] = frozenset(OUTPUT_NAMES)

#: How the surrogate normalises an output (card ``outputs[*].reference``).
ReferenceName = Literal["static_deflection", "static_acceleration", "none"]

#: Verdict of a passage; ``unknown`` when an input lies outside the model's validated domain.
Verdict = Literal["pass", "warning", "fail", "unknown"]
VERDICTS: tuple[str, ...] = get_args(Verdict)
#: State of a retrain job; ``queued`` and ``running`` are active, the others terminal
#: (``rejected``: the candidate failed the activation gate and was never written;
#: ``cancelled``: stopped by an admin).
JobStatus = Literal["queued", "running", "succeeded", "rejected", "failed", "cancelled"]
JOB_STATUSES: tuple[str, ...] = get_args(JobStatus)
