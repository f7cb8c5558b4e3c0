"""Real small predictive surrogates for the tests, fitted and exported with simcore.

:func:`build_model` fits a :class:`~simcore.surrogate.predictive.PredictiveSurrogate`
(``hidden=3, variance_hidden=2, max_epochs=30``) on a few hundred synthetic passages whose
responses grow with speed and fall with E, and writes it with simcore's exporter
(``simcore.surrogate.artifact.write_artifact``), card schema version 2. The fit is done once per
process and ``(n_outputs, seed)``, the export once per process and ``(bridge, n_outputs, seed,
gate)``; every artifact is a copy of that export, its card's ``version`` and ``created_at`` set
(:func:`install_copy`: a millisecond against 50 ms for the ONNX conversion).

The retrain worker targets of the tests live in ``tests/app/retrainfactory.py``.
"""

from __future__ import annotations

import atexit
import hashlib
import json
import os
import shutil
import tempfile
from datetime import UTC, datetime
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


def install_copy(source: Path, models_dir: Path, bridge_id: str, version: str) -> Path:
    """Copy the model directory ``source`` to ``models_dir/bridge_id/version`` atomically, its
    card's ``version`` and ``created_at`` set (the ONNX file and every other card field are
    the exported ones; the card keeps simcore's layout: indent 2, trailing newline)."""
    parent = Path(models_dir) / bridge_id
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{version}.", dir=parent))
    try:
        staging.chmod(0o755)
        shutil.copy2(source / "model.onnx", staging / "model.onnx")
        card = json.loads((source / "card.json").read_text(encoding="utf-8"))
        card["version"] = version
        card["created_at"] = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        (staging / "card.json").write_text(json.dumps(card, indent=2) + "\n", encoding="utf-8")
        os.rename(staging, parent / version)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return parent / version


@lru_cache(maxsize=16)
def exported(bridge_id: str, n_outputs: int, seed: int, gate: GateKind) -> Path:
    """simcore's export of the fit for ``bridge_id`` (version ``1``), once per process, in a
    temporary directory removed at exit."""
    from simcore.surrogate.artifact import write_artifact

    root = Path(tempfile.mkdtemp(prefix="bridgesafe-test-models-"))
    atexit.register(shutil.rmtree, root, True)
    trained = _trained(n_outputs, seed)
    return write_artifact(trained, root, bridge_id, "1",
                          description="small predictive surrogate on synthetic data, for tests",
                          gate=_gate(gate, trained))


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
    target = Path(models_dir) / bridge_id / version
    if target.exists():
        shutil.rmtree(target)
    return install_copy(exported(bridge_id, n_outputs, seed, gate), Path(models_dir), bridge_id,
                        version)
