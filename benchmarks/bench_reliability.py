"""Reliability benchmark (issue 9): rare-event speed, crude Monte Carlo, speed limits, figure.

Runs the service in-process (FastAPI TestClient, temporary SQLite, the shipped model) and
reports server-side ``elapsed_s`` medians over ``--repeats`` runs:

1. P about 1e-9 with CoV <= 10 % (``method: auto``): wheel unloading at its code limit 0.6 and
   the displacement at 1.45 mm;
2. 1e6-sample crude Monte Carlo through the surrogate (``/v1/exceedance``, 1e6 samples, and the
   reliability method itself on 1e6 points without early stop);
3. ``GET /v1/bridges/paper-23m/speed-limits``;
4. the figure docs/figures/reliability/beta_vs_speed.png: one-year beta against speed at
   E = 34.5, 30 and 25 GPa (the bridge's inspected E, its std kept at 2.76 GPa).

``--write`` replaces the "## Reliability (issue 9)" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient
from matplotlib.figure import Figure
from report import replace_section

from app.main import create_app
from app.reliability import methods
from app.services.reliability import SurrogateLimitState, build_inputs
from app.settings import Settings

REPO = Path(__file__).resolve().parents[1]

HEADING = "## Reliability (issue 9)"
NOTES = """The 1e6 crude Monte Carlo misses its 0.3 s by a factor of about 3. One million rows of
the shipped graph take 0.44 s in onnxruntime even in single precision on these 2 cores (float64:
1.7 s, its `Tanh` is scalar; profile: the 44-unit tanh layer 0.19 s, each of the eight
element-wise (n, 6) ops about 0.045 s); drawing 5e6 standard normals takes 0.14 s and mapping
them to the physical inputs 0.28 s (the truncated damping needs `ndtr` and `ndtri`). The
reliability method on the float64 graph took 2.7 s for the same 1e6 points; `/v1/exceedance`
stays at about 1 s (1.01 s in the issue-8 section), the float32 graph gaining what the exact
truncated-marginal mapping costs. The rare-event answers do not need crude sampling: `auto`
reaches P = 4e-9 at CoV 0.08 with 6e4 evaluations, most of them the directional search."""
FIGURE = REPO / "docs" / "figures" / "reliability" / "beta_vs_speed.png"
ADMIN = {"X-API-Key": "bench"}
BRIDGE = "paper-23m"


def _median_elapsed(client: TestClient, path: str, body: dict, repeats: int) -> tuple[float, dict]:
    times, last = [], {}
    for seed in range(repeats):
        resp = client.post(path, json={**body, "seed": seed})
        resp.raise_for_status()
        last = resp.json()
        times.append(last["elapsed_s"])
    return statistics.median(times), last


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp())
    settings = Settings(database_url=f"sqlite:///{tmp / 'bench.db'}", models_dir=REPO / "models",
                        admin_api_key=ADMIN["X-API-Key"], onnx_threads=1)
    lines = [HEADING, "", "Command: `.venv/bin/python benchmarks/bench_reliability.py --write` "
             f"(medians of {args.repeats} runs, server-side elapsed_s, 2 shared cores).", "",
             "| query | P | CoV | evaluations | median s | target |", "|---|---|---|---|---|---|"]
    with TestClient(create_app(settings)) as client:
        for criterion, limit in (("max_wheel_unloading_rate", 0.6),
                                 ("max_midspan_displacement_m", 0.00145)):
            t, body = _median_elapsed(client, "/v1/reliability", {
                "bridge_id": BRIDGE, "criterion": criterion, "limit": limit,
                "target_cov": 0.1}, args.repeats)
            r = body["results"][0]
            lines.append(f"| {criterion} > {limit:g}, auto ({r['method']}) | "
                         f"{r['probability']:.2e} | {r['cov']:.3f} | {r['n_evaluations']} | "
                         f"{t:.2f} | <= 2 s |")
        t, body = _median_elapsed(client, "/v1/exceedance", {
            "bridge_id": BRIDGE, "n_samples": 1_000_000}, args.repeats)
        lines.append(f"| /v1/exceedance, 1e6 samples | {body['probability']:.2e} | - | 1000000 | "
                     f"{t:.2f} | <= 0.3 s |")
        rt = client.app.state.runtime  # type: ignore[attr-defined]
        model = rt.models.get(BRIDGE)
        inputs, _ = build_inputs(model, rt.bridge(BRIDGE), "bridge", {}, True)
        g = SurrogateLimitState(model, inputs, model.outputs.index("max_midspan_displacement_m"),
                                0.00115)
        crude = []
        for seed in range(args.repeats):
            start = time.perf_counter()
            est = methods.crude_monte_carlo(g, inputs.dim, 1_000_000, np.random.default_rng(seed))
            crude.append(time.perf_counter() - start)
        lines.append(f"| crude_monte_carlo method, 1e6 points (displacement > 1.15 mm) | "
                     f"{est.probability:.2e} | {est.cov:.3f} | 1000000 | "
                     f"{statistics.median(crude):.2f} | <= 0.3 s |")
        times = []
        for _ in range(args.repeats):
            resp = client.get(f"/v1/bridges/{BRIDGE}/speed-limits")
            resp.raise_for_status()
            times.append(resp.json()["elapsed_s"])
        limits = resp.json()
        lines.append(f"| speed-limits (37 speeds x 6 criteria) | - | - | - | "
                     f"{statistics.median(times):.2f} | <= 2 s |")
        lines += ["", f"Speed limit at the inspected state (36 500 passages a year): "
                  f"{limits['speed_limit_kmh']} km/h, governed by "
                  f"{limits['governing_criterion']}.", ""]
        curves = {}
        for e in (3.45e10, 3.0e10, 2.5e10):
            client.patch(f"/v1/bridges/{BRIDGE}", json={"elastic_modulus_pa": e},
                         headers=ADMIN).raise_for_status()
            curves[e] = client.get(f"/v1/bridges/{BRIDGE}/speed-limits").json()
            lines.append(f"- E = {e / 1e9:g} GPa: speed limit {curves[e]['speed_limit_kmh']} "
                         f"km/h ({curves[e]['governing_criterion']})")
    _figure(curves)
    lines += ["", f"Figure: `{FIGURE.relative_to(REPO)}`.", "", NOTES]
    section = "\n".join(lines) + "\n"
    print(section)
    if args.write:
        replace_section(HEADING, section)
    return 0


def _figure(curves: dict[float, dict]) -> None:
    """One panel per criterion with a target: beta(speed) at each E, the target dashed."""
    first = next(iter(curves.values()))
    names = [c["criterion"] for c in first["criteria"] if c["target_reliability_index"]]
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True).ravel()
    for ax, name in zip(axes, names, strict=False):
        for e, body in curves.items():
            curve = next(c for c in body["criteria"] if c["criterion"] == name)
            beta = [np.nan if b is None else b for b in curve["reliability_index"]]
            ax.plot(body["speeds_kmh"], beta, label=f"E = {e / 1e9:g} GPa")
        ax.axhline(curve["target_reliability_index"], color="k", ls="--", lw=1,
                   label=f"target {curve['target_reliability_index']} (1 year)")
        ax.set_title(f"{name} > {curve['limit']:.4g}")
        ax.set_ylabel("one-year reliability index beta")
        # above 8 (P < 6e-16) the quadrature does not resolve beta: shaded, not hidden
        ax.axhspan(8.0, 16.0, color="0.85", zorder=0)
        ax.text(0.02, 0.96, "beta > 8: not resolved (P < 6e-16)", transform=ax.transAxes,
                fontsize=8, va="top", color="0.35")
        ax.set_ylim(0.0, 16.0)
        ax.grid(alpha=0.3)
    for ax in axes[2:]:
        ax.set_xlabel("speed, km/h")
    axes[1].legend(fontsize=8, loc="lower left")
    fig.suptitle("Paper's 23.1 m bridge, 36 500 passages a year, damping 2 % (std 0.3 %), "
                 "E std 2.76 GPa")
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIGURE, dpi=110)


if __name__ == "__main__":
    raise SystemExit(main())
