"""Surrogate figures (issues 4, 8): training time, ONNX throughput, fresh-sample accuracy and
calibration of the predictive surrogate.

Usage::

    .venv/bin/python benchmarks/bench_surrogate.py [--model models/paper-23m/1]
        [--dataset D.csv] [--fresh F1.csv --fresh F2.csv]

Defaults: the shipped model, its training dataset (from its card) and the committed fresh sets
``table3-n100-seed101`` and ``envelope-n300-seed102``. The accuracy part retrains the default
predictive surrogate (seed 0) and evaluates it on every fresh set (error of the expected value,
skill, coverage of the 90 % interval of one passage). Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

from simcore.montecarlo.dataset import read_dataset
from simcore.montecarlo.schema import DEFAULT_FEATURES
from simcore.surrogate import BayesianRegularizationRegressor, MultiOutputSurrogate
from simcore.surrogate.onnx_export import build_onnx_model
from simcore.surrogate.training import evaluate_on, train_surrogate

SHIPPED = Path("models/paper-23m/1")
FRESH = [
    Path("models/paper-23m/datasets/table3-n100-seed101.csv"),
    Path("models/paper-23m/datasets/envelope-n300-seed102.csv"),
]


def training_time(dataset: Path | None, n: int = 1000, repeats: int = 3) -> dict:
    """Median wall time of one BR fit (10 hidden, 1000 epochs max) on ``n`` samples."""
    if dataset is not None:
        data = read_dataset(dataset)
        x = data.matrix(list(DEFAULT_FEATURES))[:n]
        y = data.matrix(["max_midspan_displacement_m"])[:n, 0]
    else:
        rng = np.random.default_rng(0)
        x = rng.uniform(-1, 1, (n, 4))
        y = np.sin(2 * x[:, 0]) + x[:, 1] * x[:, 2] + 0.3 * x[:, 3] ** 2
    times, epochs = [], []
    for seed in range(repeats):
        start = time.perf_counter()
        model = BayesianRegularizationRegressor(random_state=seed).fit(x, y)
        times.append(time.perf_counter() - start)
        epochs.append(model.n_epochs_)
    return {"n_samples": len(y), "median_s": statistics.median(times), "epochs": epochs}


def onnx_throughput(
    model_dir: Path | None, n: int = 1_000_000, repeats: int = 7, n_synthetic: int = 6
) -> dict:
    """Median wall time of ``n`` predictions in one onnxruntime call (after one warm-up).

    Without ``model_dir``, a synthetic graph of ``n_synthetic`` 4-10-1 networks is timed.
    """
    if model_dir is not None:
        card = json.loads((model_dir / "card.json").read_text())
        session = ort.InferenceSession(str(model_dir / "model.onnx"))
        lows = np.array([f["min"] for f in card["features"]])
        highs = np.array([f["max"] for f in card["features"]])
        n_outputs = len(card["outputs"])
    else:
        rng = np.random.default_rng(0)
        x = rng.uniform(-1, 1, (200, 4))
        y = np.column_stack([np.sin(x[:, 0] + k) for k in range(n_synthetic)])
        est = MultiOutputSurrogate(BayesianRegularizationRegressor(max_epochs=20)).fit(x, y)
        session = ort.InferenceSession(build_onnx_model(est.networks_).SerializeToString())
        lows, highs, n_outputs = -np.ones(4), np.ones(4), n_synthetic
    x = np.random.default_rng(1).uniform(lows, highs, (n, lows.size))
    session.run(None, {"features": x})
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        session.run(None, {"features": x})
        times.append(time.perf_counter() - start)
    return {"n": n, "n_outputs": n_outputs, "median_s": statistics.median(times)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=SHIPPED, help="exported model directory")
    parser.add_argument("--dataset", type=Path, help="training dataset (default: the card's)")
    parser.add_argument("--fresh", type=Path, action="append", help="fresh datasets")
    args = parser.parse_args()
    if args.model.is_dir():
        card = json.loads((args.model / "card.json").read_text())
        args.dataset = args.dataset or Path(card["dataset"]["file"])
    else:
        args.model = None
    args.fresh = args.fresh or [p for p in FRESH if p.is_file()]
    result: dict = {
        "br_training_1000": training_time(args.dataset),
        "onnx_1e6": onnx_throughput(args.model),
        "onnx_1e6_one_network": onnx_throughput(None, n_synthetic=1),
    }
    if args.dataset is not None and args.fresh:
        start = time.perf_counter()
        trained = train_surrogate(args.dataset, seed=0)
        result["default_surrogate"] = {
            "train_s": time.perf_counter() - start,
            "held_out": trained.metrics,
            "surrogate_log_std": dict(
                zip(trained.outputs, trained.estimator.surrogate_log_std_.tolist(), strict=True)
            ),
            "fresh": {str(path): evaluate_on(trained, path) for path in args.fresh},
        }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
