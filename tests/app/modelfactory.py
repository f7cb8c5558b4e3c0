"""Real small predictive surrogates for the tests, fitted and exported with simcore.

:func:`build_model` fits a :class:`~simcore.surrogate.predictive.PredictiveSurrogate`
(``hidden=3, variance_hidden=2, max_epochs=30``) on a few hundred synthetic passages whose
responses grow with speed and fall with E, and writes it with simcore's exporter
(``simcore.surrogate.artifact.write_artifact``), card schema version 2. The fit is done once per
process and ``(n_outputs, seed)``; every further artifact is a fresh export of it.

The retrain worker targets of the tests live in ``tests/app/retrainfactory.py``.
"""

from __future__ import annotations

import hashlib
import shutil
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np

FEATURES = [
    {"name": "elastic_modulus_pa", "unit": "Pa", "min": 2.7e10, "max": 4.2e10},
    {"name": "damping_ratio", "unit": "1", "min": 0.01, "max": 0.035},
    {"name": "carbody_mass_kg", "unit": "kg", "min": 38000.0, "max": 50000.0},
    {"name": "speed_kmh", "unit": "km/h", "min": 200.0, "max": 380.0},
]
#: Output name, unit, value at the paper point (E 34.5 GPa, 300 km/h) of the synthetic
#: responses and their log-scale scatter over "irregularity seeds" (about the paper point's
#: 20-seed CoVs).
OUTPUTS = [
    ("max_midspan_displacement_m", "m", 1.0e-3, 0.017),
    ("max_deck_acceleration_m_s2", "m/s^2", 1.0, 0.196),
    ("max_wheel_unloading_rate", "1", 0.2, 0.40),
    ("max_derailment_coefficient", "1", 0.15, 0.35),
    ("max_carbody_vertical_acceleration_m_s2", "m/s^2", 0.3, 0.159),
    ("max_carbody_lateral_acceleration_m_s2", "m/s^2", 0.2, 0.226),
]
#: Synthetic passages per fit (80 % train, 20 % held out for sigma_e and the metrics).
N_SYNTHETIC = 300
GateKind = Literal["passed", "failed"] | None


def synthetic_passages(n: int, n_outputs: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``(x, y)``: features uniform in :data:`FEATURES`, responses lognormal around
    ``typical * (3.45e10 / E)^a * (v / 300)^2 * (M / 44 t)^0.3``."""
    rng = np.random.default_rng(seed)
    lo = np.array([f["min"] for f in FEATURES])
    hi = np.array([f["max"] for f in FEATURES])
    x = lo + (hi - lo) * rng.random((n, len(FEATURES)))
    outputs = OUTPUTS[:n_outputs]
    typical = np.array([o[2] for o in outputs])
    scatter = np.array([o[3] for o in outputs])
    e_power = np.array([1.0, 0.5, 0.3, 0.3, 0.4, 0.4])[:n_outputs]
    trend = ((3.45e10 / x[:, [0]]) ** e_power * (x[:, [3]] / 300.0) ** 2
             * (x[:, [2]] / 44_000.0) ** 0.3)
    y = typical * trend * np.exp(scatter * rng.standard_normal((n, n_outputs)))
    return x, y


@lru_cache(maxsize=8)
def _trained(n_outputs: int, seed: int):  # type: ignore[no-untyped-def]
    from simcore.surrogate.training import HYPERPARAMETERS, TrainedSurrogate, fit_predictive

    names = [o[0] for o in OUTPUTS[:n_outputs]]
    x, y = synthetic_passages(N_SYNTHETIC, n_outputs, seed)
    hyper = {"hidden": 3, "variance_hidden": 2, "max_epochs": 30}
    estimator, metrics = fit_predictive(x, y, names, hyperparameters=hyper, seed=seed)
    params = estimator.get_params()
    return TrainedSurrogate(
        estimator=estimator,
        features=[f["name"] for f in FEATURES],
        outputs=names,
        metrics=metrics,
        dataset={"file": "synthetic", "sha256": hashlib.sha256(x.tobytes()).hexdigest(),
                 "n_samples": N_SYNTHETIC, "plan": "synthetic", "seed": seed},
        hyperparameters={k: params[k] for k in HYPERPARAMETERS},
        bridge={"span_m": 23.1},
        irregularity={"spectrum": "german_low", "min_wavelength_m": 1.0,
                      "max_wavelength_m": 80.0},
        envelope={f["name"]: (f["min"], f["max"]) for f in FEATURES},
        data_ranges={f["name"]: (float(x[:, k].min()), float(x[:, k].max()))
                     for k, f in enumerate(FEATURES)},
    )


def _gate(kind: GateKind, trained):  # type: ignore[no-untyped-def]
    if kind is None:
        return None
    from simcore.surrogate.card import GateResult
    from simcore.surrogate.gate import DEFAULT_THRESHOLDS

    passed = kind == "passed"
    return GateResult(
        passed=passed,
        checked_at="2026-12-13T08:00:00Z",
        validation={"file": "validation.csv", "sha256": "0" * 64, "n_samples": 60,
                    "plan": "table3", "seed": 7},
        thresholds=DEFAULT_THRESHOLDS,
        metrics=trained.metrics,
        active_model=None,
        active_metrics=None,
        reasons=[] if passed else ["validation set has 12 passages, needs at least 40"],
    )


def build_model(models_dir: Path, bridge_id: str = "paper-23m", version: str = "1",
                n_outputs: int = 6, seed: int = 0, gate: GateKind = "passed") -> Path:
    """Write ``models_dir/bridge_id/version/{model.onnx, card.json}``; returns the directory.

    Parameters
    ----------
    n_outputs
        The first ``n_outputs`` of :data:`OUTPUTS`.
    seed
        Seeds the synthetic data, the split and the networks.
    gate
        The card's activation gate: ``"passed"``, ``"failed"`` or ``None`` (no gate).
    """
    from simcore.surrogate.artifact import write_artifact

    trained = _trained(n_outputs, seed)
    target = Path(models_dir) / bridge_id / version
    if target.exists():
        shutil.rmtree(target)
    return write_artifact(trained, Path(models_dir), bridge_id, version,
                          description="small predictive surrogate on synthetic data, for tests",
                          gate=_gate(gate, trained))

