"""Write a model artifact ``<models_dir>/<bridge_id>/<version>/{model.onnx, card.json}``.

The layout and card keys are the contract of ``docs/model_artifact.md``. Writing is atomic: both
files go to a hidden temporary directory next to the target, are fsynced, and the directory is
renamed into place; an existing version directory is never touched.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from datetime import UTC, datetime
from pathlib import Path

import onnx

from simcore import __version__
from simcore.surrogate.card import (
    CARD_SCHEMA_VERSION,
    GateResult,
    ModelCard,
)
from simcore.surrogate.physics import reference_kind
from simcore.surrogate.predictive_onnx import INPUT_NAME, OPSET, OUTPUT_NAMES, predictive_onnx_model
from simcore.surrogate.training import TrainedSurrogate

ONNX_FILE = "model.onnx"
CARD_FILE = "card.json"


class ArtifactExistsError(FileExistsError):
    """The target version directory exists already; versions are immutable."""


def build_card(
    trained: TrainedSurrogate,
    bridge_id: str,
    version: str,
    onnx_sha256: str,
    description: str,
    gate: GateResult | None = None,
) -> ModelCard:
    """The validated ``card.json`` content of a trained surrogate (``docs/model_artifact.md``).

    Raises
    ------
    pydantic.ValidationError
        If a value breaks the card schema (e.g. a non-finite metric).
    """
    ranges = trained.feature_ranges()
    estimator = trained.estimator
    sigma_e = dict(zip(trained.outputs, estimator.surrogate_log_std_.tolist(), strict=True))
    return ModelCard.model_validate(
        {
            "schema_version": CARD_SCHEMA_VERSION,
            "bridge_id": bridge_id,
            "version": version,
            "created_at": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "simcore_version": __version__,
            "description": description,
            "features": [
                {"name": name, "unit": trained.units[name], "min": lo, "max": hi}
                for name, (lo, hi) in zip(trained.features, ranges, strict=True)
            ],
            "outputs": [
                {
                    "name": name,
                    "unit": trained.units[name],
                    "reference": reference_kind(name),
                    "surrogate_log_std": sigma_e[name],
                    "metrics": trained.metrics[name],
                }
                for name in trained.outputs
            ],
            "physics": estimator.physics_.to_dict(),
            "onnx": {
                "file": ONNX_FILE,
                "sha256": onnx_sha256,
                "input_name": INPUT_NAME,
                "outputs": dict(zip(
                    ("expected", "log_location", "log_scale_passage", "log_scale"),
                    OUTPUT_NAMES,
                    strict=True,
                )),
                "opset": OPSET,
            },
            "dataset": trained.dataset,
            "trainer": {"name": trained.trainer, "hyperparameters": trained.hyperparameters},
            "bridge": trained.bridge,
            "irregularity": trained.irregularity,
            "gate": gate,
        }
    )


def write_artifact(
    trained: TrainedSurrogate,
    models_dir: Path,
    bridge_id: str,
    version: str,
    description: str = "",
    gate: GateResult | None = None,
) -> Path:
    """Export ``trained`` to ``models_dir/bridge_id/version/`` atomically; return that directory.

    Parameters
    ----------
    trained : TrainedSurrogate
        The fitted, calibrated surrogate.
    models_dir : Path
        Root of the model registry.
    bridge_id, version : str
        Plain directory names.
    description : str
        Free text for the card.
    gate : GateResult or None
        The activation gate's verdict (:mod:`simcore.surrogate.gate`); app only activates a
        model on its own when the card records a passed gate.

    Raises
    ------
    ArtifactExistsError
        If the version directory already exists.
    ValueError
        If ``bridge_id`` or ``version`` is not a plain directory name.
    """
    for label, name in (("bridge_id", bridge_id), ("version", version)):
        if not name or name in {".", ".."} or "/" in name or "\\" in name or name.startswith("."):
            raise ValueError(f"{label} {name!r} is not a plain directory name")
    parent = Path(models_dir) / bridge_id
    target = parent / version
    if target.exists():
        raise ArtifactExistsError(f"model version {target} exists already")
    parent.mkdir(parents=True, exist_ok=True)
    model_bytes = predictive_onnx_model(trained.estimator, graph_name=bridge_id).SerializeToString()
    onnx.checker.check_model(model_bytes)
    card = build_card(
        trained, bridge_id, version, hashlib.sha256(model_bytes).hexdigest(), description, gate
    )
    staging = Path(tempfile.mkdtemp(prefix=f".{version}.", dir=parent))
    try:
        staging.chmod(0o755)  # mkdtemp makes it private; the service may run as another user
        _write_synced(staging / ONNX_FILE, model_bytes)
        _write_synced(staging / CARD_FILE, card.to_json().encode())
        os.rename(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    _fsync_dir(parent)
    return target


def _write_synced(path: Path, data: bytes) -> None:
    with open(path, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())


def _fsync_dir(path: Path) -> None:
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)
