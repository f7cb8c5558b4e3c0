"""The activation gate: a model must earn activation on a fresh validation campaign.

A candidate is measured on passages simulated with seeds it never saw
(:func:`~simcore.surrogate.training.distribution_metrics`), and so is the active model (its
ONNX graph, as the service runs it) on the same passages. It passes when

- the validation set has at least ``min_validation_samples`` passages;
- the mean absolute relative error of the expected mid-span displacement is at most
  ``max_displacement_mean_abs_rel_error`` and its skill at least ``min_displacement_skill``;
- every output's 90 % interval covers between ``coverage_90_min`` and ``coverage_90_max`` of
  the validation passages;
- its displacement error is at most ``1 + max_worse_than_active`` times the active model's.

The result is recorded in the card (``gate``); app activates a model on its own only when the
gate passed.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort

from simcore.montecarlo.dataset import read_dataset, sha256_file
from simcore.montecarlo.schema import DEFAULT_FEATURES
from simcore.surrogate.card import GateResult, GateThresholds, HeldOutMetrics, ModelCard
from simcore.surrogate.predictive import PredictiveDistribution
from simcore.surrogate.training import TrainedSurrogate, distribution_metrics

DISPLACEMENT = "max_midspan_displacement_m"
#: Thresholds of the service's retrain gate and of the shipped model (docs/surrogate.md).
DEFAULT_THRESHOLDS = GateThresholds(
    max_displacement_mean_abs_rel_error=0.06,
    coverage_90_min=0.75,
    coverage_90_max=0.99,
    min_displacement_skill=0.5,
    max_worse_than_active=0.10,
    min_validation_samples=40,
)


class GateRejected(RuntimeError):
    """A candidate model failed the gate; ``result`` holds the metrics and reasons."""

    def __init__(self, result: GateResult) -> None:
        super().__init__("model rejected by the activation gate: " + "; ".join(result.reasons))
        self.result = result


def onnx_distribution(model_dir: Path, x: np.ndarray) -> tuple[list[str], PredictiveDistribution]:
    """Output names and predictive distribution of an artifact's ONNX graph at features ``x``."""
    card = ModelCard.model_validate_json((model_dir / "card.json").read_text(encoding="utf-8"))
    session = ort.InferenceSession(
        str(model_dir / card.onnx.file), providers=["CPUExecutionProvider"]
    )
    names = card.onnx.outputs
    mu, sigma_a, sigma = session.run(
        [names.log_location, names.log_scale_passage, names.log_scale],
        {card.onnx.input_name: np.ascontiguousarray(x, dtype=np.float64)},
    )
    return [o.name for o in card.outputs], PredictiveDistribution(mu, sigma_a, sigma)


def check(
    candidate: TrainedSurrogate,
    validation_path: Path,
    active_model_dir: Path | None = None,
    thresholds: GateThresholds = DEFAULT_THRESHOLDS,
) -> GateResult:
    """Measure ``candidate`` (and the active model) on a validation dataset and decide."""
    dataset = read_dataset(validation_path)
    outputs = [name for name in candidate.outputs if dataset.has_values(name)]
    x, y = dataset.matrix(list(DEFAULT_FEATURES)), dataset.matrix(outputs)
    columns = [candidate.outputs.index(name) for name in outputs]
    metrics = _metrics(y, candidate.estimator.predict_distribution(x), columns, outputs)
    active_name, active_metrics = None, None
    if active_model_dir is not None:
        active_outputs, dist = onnx_distribution(Path(active_model_dir), x)
        shared = [name for name in outputs if name in active_outputs]
        picked = [active_outputs.index(name) for name in shared]
        active_metrics = _metrics(dataset.matrix(shared), dist, picked, shared)
        active_name = f"{Path(active_model_dir).parent.name}/{Path(active_model_dir).name}"
    reasons = _reasons(len(x), metrics, active_metrics, thresholds)
    meta = dataset.meta
    return GateResult(
        passed=not reasons,
        checked_at=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        validation={
            "file": Path(validation_path).name,
            "sha256": sha256_file(validation_path),
            "n_samples": len(x),
            "plan": meta.get("plan", {}).get("plan"),
            "seed": meta.get("seed"),
        },
        thresholds=thresholds,
        metrics=metrics,
        active_model=active_name,
        active_metrics=active_metrics,
        reasons=reasons,
    )


def _metrics(y: np.ndarray, dist: PredictiveDistribution, columns: list[int],
             names: list[str]) -> dict[str, HeldOutMetrics]:
    raw = distribution_metrics(y, dist.columns(columns), names)
    return {name: HeldOutMetrics.model_validate(value) for name, value in raw.items()}


def _reasons(n: int, metrics: dict[str, HeldOutMetrics],
             active: dict[str, HeldOutMetrics] | None, limits: GateThresholds) -> list[str]:
    reasons: list[str] = []
    if n < limits.min_validation_samples:
        reasons.append(f"{n} validation passages, need >= {limits.min_validation_samples}")
    disp = metrics.get(DISPLACEMENT)
    if disp is None:
        reasons.append(f"no {DISPLACEMENT} output")
    else:
        if disp.mean_abs_rel_error > limits.max_displacement_mean_abs_rel_error:
            reasons.append(f"displacement error {disp.mean_abs_rel_error:.2%} > "
                           f"{limits.max_displacement_mean_abs_rel_error:.2%}")
        if disp.skill < limits.min_displacement_skill:
            reasons.append(f"displacement skill {disp.skill:.3f} < "
                           f"{limits.min_displacement_skill:.3f}")
        reference = (active or {}).get(DISPLACEMENT)
        allowed = (1 + limits.max_worse_than_active) * (
            reference.mean_abs_rel_error if reference else np.inf)
        if reference is not None and disp.mean_abs_rel_error > allowed:
            reasons.append(f"displacement error {disp.mean_abs_rel_error:.2%} worse than the "
                           f"active model's {reference.mean_abs_rel_error:.2%} "
                           f"by more than {limits.max_worse_than_active:.0%}")
    for name, value in metrics.items():
        if not limits.coverage_90_min <= value.coverage_90 <= limits.coverage_90_max:
            reasons.append(f"{name}: 90 % interval covers {value.coverage_90:.1%}, outside "
                           f"[{limits.coverage_90_min:.0%}, {limits.coverage_90_max:.0%}]")
    return reasons


def gate_summary(result: GateResult) -> dict[str, Any]:
    """JSON form of ``result`` (for CLI output and job records)."""
    return result.model_dump(mode="json")


__all__ = ["DEFAULT_THRESHOLDS", "GateRejected", "check", "gate_summary", "onnx_distribution"]
