"""Train the predictive surrogate on a dataset and keep what the model card needs.

The paper's single-number trainers (:data:`TRAINERS`) stay for the study of paper 4.1-4.2
(:mod:`simcore.surrogate.study`); the shipped and retrained models are
:class:`~simcore.surrogate.predictive.PredictiveSurrogate`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator

from simcore.config import ConfigError, validate_config
from simcore.montecarlo.dataset import Dataset, read_dataset, sha256_file
from simcore.montecarlo.schema import DEFAULT_FEATURES, DEFAULT_OUTPUTS, UNITS
from simcore.surrogate.bayesian import BayesianRegularizationRegressor
from simcore.surrogate.comparison import GaussianProcessSurrogateRegressor, MLPSurrogateRegressor
from simcore.surrogate.levenberg_marquardt import LevenbergMarquardtRegressor
from simcore.surrogate.network import FloatArray
from simcore.surrogate.physics import PhysicsScaling
from simcore.surrogate.predictive import PredictiveDistribution, PredictiveSurrogate

#: Hyper-parameters of the predictive surrogate recorded in the card.
HYPERPARAMETERS: tuple[str, ...] = (
    "hidden", "index_hidden", "variance_hidden", "max_epochs", "random_state"
)
TRAINERS: dict[str, type[BaseEstimator]] = {
    "bayesian_regularization": BayesianRegularizationRegressor,
    "levenberg_marquardt": LevenbergMarquardtRegressor,
    "mlp": MLPSurrogateRegressor,
    "gaussian_process": GaussianProcessSurrogateRegressor,
}


@dataclass
class TrainedSurrogate:
    """A fitted predictive surrogate with its provenance and held-out metrics.

    Attributes
    ----------
    estimator : PredictiveSurrogate
        Physics-normalised lognormal model of every output, calibrated on the held-out split.
    features, outputs : list of str
        Input and output column names, in model order.
    metrics : dict
        Held-out metrics per output (:func:`distribution_metrics`).
    dataset : dict
        ``file``, ``sha256``, ``n_samples``, ``plan``, ``seed`` of the training data.
    hyperparameters : dict
        The estimator's parameters (JSON values).
    bridge, irregularity : dict
        Bridge and irregularity configs the data were made with.
    units : dict
        Unit of every feature and output.
    envelope : dict
        Sampling envelope ``(min, max)`` per feature when the data come from an envelope plan.
    """

    estimator: PredictiveSurrogate
    features: list[str]
    outputs: list[str]
    metrics: dict[str, dict[str, float | int]]
    dataset: dict[str, Any]
    hyperparameters: dict[str, Any]
    bridge: dict[str, Any] = field(default_factory=dict)
    irregularity: dict[str, Any] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=lambda: dict(UNITS))
    envelope: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: Range of each feature in the training data.
    data_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)

    trainer = "predictive_lognormal"

    def feature_ranges(self) -> list[tuple[float, float]]:
        """Validated range ``(min, max)`` of every feature, in its unit.

        The sampling envelope where the plan had one (a space-filling design covers it up to
        its edges, so 200 and 380 km/h are inside an envelope of 200-380 km/h), else the range
        of the training data.
        """
        return [self.envelope.get(name, self.data_ranges[name]) for name in self.features]

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Expected responses ``(n, n_outputs)`` for raw features ``(n, n_features)``."""
        return self.estimator.predict(x)

    def to_state(self) -> dict[str, Any]:
        """Everything above as JSON values and arrays (:mod:`simcore.surrogate.bundle`)."""
        return {
            "estimator": self.estimator.to_state(),
            "features": self.features,
            "outputs": self.outputs,
            "metrics": self.metrics,
            "dataset": self.dataset,
            "hyperparameters": self.hyperparameters,
            "bridge": self.bridge,
            "irregularity": self.irregularity,
            "units": self.units,
            "envelope": {name: list(bounds) for name, bounds in self.envelope.items()},
            "data_ranges": {name: list(bounds) for name, bounds in self.data_ranges.items()},
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> TrainedSurrogate:
        """Inverse of :meth:`to_state`.

        Raises
        ------
        ValueError
            If the estimator's state is inconsistent
            (:meth:`PredictiveSurrogate.from_state`) or its outputs are not ``outputs``.
        """
        trained = cls(
            estimator=PredictiveSurrogate.from_state(state["estimator"]),
            features=list(state["features"]),
            outputs=list(state["outputs"]),
            metrics=state["metrics"],
            dataset=state["dataset"],
            hyperparameters=state["hyperparameters"],
            bridge=state["bridge"],
            irregularity=state["irregularity"],
            units=state["units"],
            envelope={name: (float(lo), float(hi)) for name, (lo, hi) in state["envelope"].items()},
            data_ranges={name: (float(lo), float(hi))
                         for name, (lo, hi) in state["data_ranges"].items()},
        )
        if list(trained.estimator.outputs) != trained.outputs:
            raise ValueError(f"the estimator's outputs {list(trained.estimator.outputs)} are not "
                             f"{trained.outputs}")
        return trained


def available_outputs(dataset: Dataset, outputs: Sequence[str] = DEFAULT_OUTPUTS) -> list[str]:
    """The ``outputs`` that have a finite value on every successful sample of ``dataset``."""
    return [name for name in outputs if dataset.has_values(name)]


def make_trainer(name: str, hyperparameters: Mapping[str, Any], seed: int) -> BaseEstimator:
    """A single-output trainer from its name and parameters (``random_state`` set from seed).

    Raises
    ------
    ValueError
        For an unknown trainer or hyper-parameter.
    """
    if name not in TRAINERS:
        raise ValueError(f"unknown trainer {name!r}; choose from {', '.join(TRAINERS)}")
    estimator = TRAINERS[name]()
    unknown = set(hyperparameters) - set(estimator.get_params())
    if unknown:
        raise ValueError(f"{name} has no hyper-parameter {', '.join(sorted(unknown))}")
    return estimator.set_params(**{**hyperparameters, "random_state": seed})


def scatter_of(dataset: Dataset | None, outputs: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Std and coefficient of variation of each output over a scatter-plan dataset."""
    result: dict[str, dict[str, Any]] = {}
    for name in outputs:
        if dataset is None or not dataset.has_values(name) or dataset.ok.sum() < 2:
            result[name] = {"std": None, "cov": None, "n_seeds": 0}
            continue
        values = dataset.matrix([name])[:, 0]
        std = float(np.std(values, ddof=1))
        mean = float(np.mean(values))
        result[name] = {
            "std": std,
            "cov": std / abs(mean) if mean else None,
            "n_seeds": int(values.size),
        }
    return result


def split_indices(n: int, test_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random ``(train, test)`` index arrays; ``test_fraction`` of ``n`` held out."""
    if not 0.0 < test_fraction < 1.0:
        raise ValueError("test_fraction must be in (0, 1)")
    order = np.random.default_rng(seed).permutation(n)
    n_test = max(1, int(round(test_fraction * n)))
    return order[n_test:], order[:n_test]


def _display_path(path: Path) -> str:
    """``path`` relative to the working directory when inside it, else absolute."""
    resolved = path.resolve()
    try:
        return str(resolved.relative_to(Path.cwd()))
    except ValueError:
        return str(resolved)


def distribution_metrics(
    y: FloatArray, dist: PredictiveDistribution, outputs: Sequence[str]
) -> dict[str, dict[str, float | int]]:
    """Held-out metrics per output of a predictive distribution against observed passages.

    Returns
    -------
    dict
        Per output: ``n``; ``mean_abs_rel_error``, ``max_abs_rel_error`` of the expected
        value [1]; ``rmse`` [output unit]; ``skill``, :math:`R^2 = 1 - MSE / Var(y)` (0: no
        better than the constant mean); ``coverage_90``, the share of observations inside
        the predicted [5 %, 95 %] interval of one passage.
    """
    expected = dist.expected
    low, high = dist.quantile(0.05), dist.quantile(0.95)
    result: dict[str, dict[str, float | int]] = {}
    for k, name in enumerate(outputs):
        rel = np.abs(expected[:, k] / y[:, k] - 1.0)
        mse = float(np.mean((expected[:, k] - y[:, k]) ** 2))
        variance = float(np.var(y[:, k]))
        result[name] = {
            "n": int(len(y)),
            "mean_abs_rel_error": float(np.mean(rel)),
            "max_abs_rel_error": float(np.max(rel)),
            "rmse": float(np.sqrt(mse)),
            "skill": 1.0 - mse / variance if variance > 0 else 0.0,
            "coverage_90": float(np.mean((y[:, k] >= low[:, k]) & (y[:, k] <= high[:, k]))),
        }
    return result


def fit_predictive(
    x: FloatArray,
    y: FloatArray,
    outputs: Sequence[str],
    physics: PhysicsScaling | None = None,
    hyperparameters: Mapping[str, Any] | None = None,
    test_fraction: float = 0.2,
    seed: int = 0,
) -> tuple[PredictiveSurrogate, dict[str, dict[str, float | int]]]:
    """Fit a :class:`PredictiveSurrogate` on a random split, calibrate and measure it.

    The held-out split sets the surrogate's own error :math:`\\sigma_e` and gives the
    metrics. Returns ``(estimator, metrics)``.

    Raises
    ------
    ValueError
        Too few samples (fewer than 10), an unknown hyper-parameter, or a target <= 0.
    """
    if len(x) < 10:
        raise ValueError(f"only {len(x)} successful samples, need >= 10")
    template = PredictiveSurrogate(physics=physics, outputs=tuple(outputs))
    unknown = set(hyperparameters or {}) - set(template.get_params())
    if unknown:
        raise ValueError(f"the predictive surrogate has no parameter {', '.join(sorted(unknown))}")
    params = {**(hyperparameters or {}), "random_state": seed}
    train, test = split_indices(len(x), test_fraction, seed)
    estimator = template.set_params(**params).fit(x[train], y[train])
    estimator.calibrate(x[test], y[test])
    metrics = distribution_metrics(y[test], estimator.predict_distribution(x[test]), outputs)
    return estimator, metrics


def train_surrogate(
    dataset_path: Path,
    features: Sequence[str] = DEFAULT_FEATURES,
    outputs: Sequence[str] | None = None,
    hyperparameters: Mapping[str, Any] | None = None,
    test_fraction: float = 0.2,
    seed: int = 0,
) -> TrainedSurrogate:
    """Fit the predictive surrogate on a dataset's training split; measure it on the rest.

    Parameters
    ----------
    dataset_path : Path
        Monte-Carlo dataset CSV (its sidecar's base config gives the bridge and train).
    features : sequence of str
        Input columns: the four plan parameters, in :data:`DEFAULT_FEATURES` order.
    outputs : sequence of str or None
        Output columns; None takes the default outputs present in the dataset.
    hyperparameters : mapping or None
        :class:`PredictiveSurrogate` parameters (e.g. ``{"hidden": 10}``).
    test_fraction : float
        Held-out share for the calibration and the card's metrics.
    seed : int
        Seeds the split and the initial weights.

    Raises
    ------
    ValueError
        If the dataset has too few successful samples or lacks a requested column.
    """
    if tuple(features) != DEFAULT_FEATURES:
        raise ValueError(f"the predictive surrogate takes {', '.join(DEFAULT_FEATURES)}")
    dataset = read_dataset(dataset_path)
    chosen = available_outputs(dataset) if outputs is None else list(outputs)
    if not chosen:
        raise ValueError(f"{dataset_path} has none of the outputs {', '.join(DEFAULT_OUTPUTS)}")
    missing = [name for name in (*features, *chosen) if not dataset.has_values(name)]
    if missing:
        raise ValueError(f"{dataset_path} lacks finite values of {', '.join(missing)}")
    x, y = dataset.matrix(list(features)), dataset.matrix(chosen)
    base = dataset.meta.get("base_config", {})
    try:
        passage = validate_config({key: base[key] for key in ("bridge", "train") if key in base})
    except ConfigError as exc:
        raise ValueError(f"{dataset_path}: base_config: {exc}") from exc
    physics = PhysicsScaling.for_passage(passage.bridge, passage.train)
    try:
        estimator, metrics = fit_predictive(
            x, y, chosen, physics, hyperparameters, test_fraction, seed
        )
    except ValueError as exc:
        raise ValueError(f"{dataset_path}: {exc}") from exc
    irregularity = {k: v for k, v in base.get("irregularity", {}).items() if k != "seed"}
    plan = dataset.meta.get("plan", {})
    envelope = {
        name: (float(bounds[0]), float(bounds[1]))
        for name, bounds in (plan.get("envelope") or {}).items()
        if plan.get("plan") == "envelope" and name in features
    }
    params = estimator.get_params()
    return TrainedSurrogate(
        estimator=estimator,
        features=list(features),
        outputs=chosen,
        metrics=metrics,
        dataset={
            "file": _display_path(Path(dataset_path)),
            "sha256": sha256_file(dataset_path),
            "n_samples": len(x),
            "plan": plan.get("plan"),
            "seed": dataset.meta.get("seed"),
        },
        hyperparameters={k: params[k] for k in HYPERPARAMETERS},
        bridge=base.get("bridge", {}),
        envelope=envelope,
        irregularity=irregularity,
        data_ranges={
            name: (float(x[:, k].min()), float(x[:, k].max())) for k, name in enumerate(features)
        },
    )


def evaluate_on(trained: TrainedSurrogate, dataset_path: Path) -> dict[str, dict[str, Any]]:
    """Metrics of ``trained`` on another dataset (e.g. fresh samples, paper 4.2).

    Returns
    -------
    dict
        Per output present in the dataset: :func:`distribution_metrics` plus
        ``n_over_8_percent`` and ``n_over_10_percent`` (counts of :math:`|\\hat y/y - 1|` above).
    """
    dataset = read_dataset(dataset_path)
    names = [name for name in trained.outputs if dataset.has_values(name)]
    x = dataset.matrix(trained.features)
    dist = trained.estimator.predict_distribution(x)
    columns = [trained.outputs.index(name) for name in names]
    picked = dist.columns(columns)
    y = dataset.matrix(names)
    result: dict[str, dict[str, Any]] = dict(distribution_metrics(y, picked, names))
    rel = np.abs(picked.expected / y - 1.0)
    for k, name in enumerate(names):
        result[name]["n_over_8_percent"] = int(np.sum(rel[:, k] > 0.08))
        result[name]["n_over_10_percent"] = int(np.sum(rel[:, k] > 0.10))
    return result
