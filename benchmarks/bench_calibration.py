"""Calibration and extrapolation of the shipped predictive surrogate (issue 8), from committed data.

Usage::

    .venv/bin/python benchmarks/bench_calibration.py [--model models/paper-23m/1]
        [--figure docs/figures/surrogate/calibration.png]

Runs the model's ONNX graph (as the service does) on the committed car31 sets and prints one
JSON object:

- ``fresh``: per output, on the 300 fresh envelope passages (``envelope-n300-seed102``) and the
  100 fresh Table-3 passages: coverage of the 90 % interval of one passage, coverage of the
  nominal 50 % and 80 % intervals, skill (R^2 of the expected value against the constant mean),
  mean |relative error| of the expected value;
- ``extended``: at the 10 extended-domain points (``extended-n200-seed7``), the expected
  displacement against the 20-seed car31 mean;
- ``table3_mean`` and ``worst_points``: the same against 20-seed means at the Table-3 mean and at
  the five fresh points the model predicted worst.

The figure shows observed against nominal coverage per output (the calibration plot) and the
extended-domain comparison.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import onnxruntime as ort
from matplotlib.figure import Figure
from scipy import special

from simcore.montecarlo.dataset import read_dataset
from simcore.montecarlo.schema import PARAMETER_COLUMNS

DATA = Path("models/paper-23m/datasets")
NOMINAL = (0.5, 0.8, 0.9, 0.95)
DISPLACEMENT = "max_midspan_displacement_m"


class Model:
    """The artifact's ONNX graph and its output names."""

    def __init__(self, model_dir: Path) -> None:
        card = json.loads((model_dir / "card.json").read_text())
        self.outputs = [o["name"] for o in card["outputs"]]
        self.skill = {o["name"]: o["metrics"]["skill"] for o in card["outputs"]}
        self.session = ort.InferenceSession(str(model_dir / card["onnx"]["file"]))

    def run(self, x: np.ndarray) -> dict[str, np.ndarray]:
        names = [o.name for o in self.session.get_outputs()]
        return dict(zip(names, self.session.run(names, {"features": x}), strict=True))


def coverage(model: Model, path: Path) -> dict[str, dict[str, float]]:
    """Observed coverage of central intervals, skill and error per output on a fresh set."""
    data = read_dataset(path)
    out = model.run(data.matrix(list(PARAMETER_COLUMNS)))
    result = {}
    for k, name in enumerate(model.outputs):
        y = data.matrix([name])[:, 0]
        mu, sigma = out["log_location"][:, k], out["log_scale"][:, k]
        expected = out["responses"][:, k]
        row = {}
        for level in NOMINAL:
            z = float(special.ndtri(0.5 + level / 2))
            inside = (y >= np.exp(mu - z * sigma)) & (y <= np.exp(mu + z * sigma))
            row[f"coverage_{round(level * 100)}"] = float(np.mean(inside))
        row["skill"] = float(1 - np.mean((expected - y) ** 2) / np.var(y))
        row["mean_abs_rel_error"] = float(np.mean(np.abs(expected / y - 1)))
        result[name] = row
    return result


def seed_means(model: Model, path: Path) -> list[dict[str, float]]:
    """Expected displacement against the seed mean at every point of a points/scatter set."""
    data = read_dataset(path)
    x, y = data.matrix(list(PARAMETER_COLUMNS)), data.matrix([DISPLACEMENT])[:, 0]
    plan = data.meta["plan"]
    seeds = plan["n_samples"] // max(1, len(plan.get("points") or [None]))
    column = model.outputs.index(DISPLACEMENT)
    rows = []
    for start in range(0, len(x), seeds):
        block = y[start:start + seeds]
        expected = float(model.run(x[start:start + 1])["responses"][0, column])
        rows.append({
            **dict(zip(PARAMETER_COLUMNS, map(float, x[start]), strict=True)),
            "seed_mean_m": float(block.mean()),
            "seed_cov": float(block.std(ddof=1) / block.mean()),
            "expected_m": expected,
            "relative_error": expected / float(block.mean()) - 1.0,
        })
    return rows


def figure(result: dict, path: Path) -> None:
    """Calibration plot (observed vs nominal coverage per output) and extended-domain errors."""
    fig = Figure(figsize=(12, 4.8))
    left, right = fig.subplots(1, 2)
    fresh = result["fresh"]["envelope-n300-seed102"]
    for name, row in fresh.items():
        observed = [row[f"coverage_{round(level * 100)}"] for level in NOMINAL]
        left.plot(NOMINAL, observed, "o-", label=f"{name} (skill {row['skill']:.2f})")
    left.plot([0.4, 1.0], [0.4, 1.0], "k:", label="perfect calibration")
    left.fill_between([0.885, 0.915], 0.85, 0.95, color="green", alpha=0.3,
                      label="target at 90 %: 85-95 %")
    left.set_xlabel("nominal coverage of the central interval of one passage")
    left.set_ylabel("observed coverage, 300 fresh car31 passages")
    left.legend(fontsize=7)
    left.grid(True, alpha=0.3)
    ext = result["extended"]
    labels = [f"{p['elastic_modulus_pa'] / 1e9:.1f} GPa\n{p['damping_ratio'] * 100:.1f} %\n"
              f"{p['carbody_mass_kg'] / 1e3:.0f} t\n{p['speed_kmh']:.0f} km/h" for p in ext]
    errors = [100 * p["relative_error"] for p in ext]
    right.bar(range(len(ext)), errors, color=["tab:red" if abs(e) > 10 else "tab:blue"
                                               for e in errors])
    right.axhspan(-10, 10, color="green", alpha=0.1)
    right.set_xticks(range(len(ext)), labels, fontsize=6)
    right.set_ylabel("expected displacement vs 20-seed car31 mean [%]")
    right.set_title("extended domain (E 15-50 GPa, 0.5-5 %, 35-55 t, 150-420 km/h)", fontsize=9)
    right.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=Path("models/paper-23m/1"))
    parser.add_argument("--figure", type=Path, help="write the calibration plot here")
    args = parser.parse_args()
    model = Model(args.model)
    result = {
        "fresh": {name: coverage(model, DATA / f"{name}.csv")
                  for name in ("envelope-n300-seed102", "table3-n100-seed101")},
        "extended": seed_means(model, DATA / "extended-n200-seed7.csv"),
        "table3_mean": seed_means(model, DATA / "scatter-n20-seed0.csv"),
        "worst_points": seed_means(model, DATA / "worst-n100-seed8.csv"),
    }
    if args.figure:
        figure(result, args.figure)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
