"""Monitoring benchmark (issue 10): the learnt E, its interval, the drift test's delay and false
alarms, and the cost of a measured passage, through a real running service.

For each committed stream (``models/paper-23m/streams``: car31 simulations at E = 1, 0.9 and
0.85 x 34.5 GPa) and each repeat, a fresh uvicorn on a fresh SQLite file receives 200 measured
passages one by one. Repeat 0 is the committed stream itself; repeats 1.. resample its 200
simulations with replacement and draw new 2 % sensor noise (seeded), so every repeat is a real
car31 response with its own noise. After 25, 50, 100 and 200 passages ``GET /state`` gives
the posterior of E; at the end ``GET /alerts`` gives the drift alarms.

Cost: the posterior update of one passage (surrogate on the coarse grid, spline refinement,
sums) timed in-process (median of 500), and POST /v1/passages with measured values at
100 req/s open loop against the service (p50, p99), after a 2 s warm-up at 50 req/s (the
first measured passage of a process builds the float32 bulk graph).

Prints a markdown section; ``--write`` replaces "## Monitoring (issue 10)" in
docs/benchmarks.md and writes the figures under docs/figures/monitoring/.
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import http.client
import json
import signal
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from bench_service import free_port, start_server, steady
from matplotlib.figure import Figure
from report import replace_section

from app.monitoring.cusum import CusumParams, CusumState, step
from app.monitoring.monitor import Monitor, MonitoredPassage
from app.monitoring.residuals import SensorNoise
from app.surrogate import Surrogate

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO / "models"
STREAMS = MODELS / "paper-23m" / "streams"
FIGURES = REPO / "docs" / "figures" / "monitoring"
HEADING = "## Monitoring (issue 10)"
NAMES = ("healthy-n200-seed401", "e090-n200-seed402", "e085-n200-seed403")
CHECKS = (25, 50, 100, 200)
BRIDGE = "/v1/bridges/paper-23m"


def load(name: str) -> tuple[list[dict[str, Any]], list[dict[str, str]], dict[str, Any]]:
    """The committed requests, their simulations and the stream's metadata."""
    path = STREAMS / f"{name}.jsonl"
    meta = json.loads(path.with_suffix(".json").read_text())
    sims = list(csv.DictReader((STREAMS / meta["simulations"]["file"]).open()))
    return [json.loads(line) for line in path.read_text().splitlines()], sims, meta


def resampled(name: str, repeat: int) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Repeat 0: the committed stream; else its simulations resampled, with new noise."""
    requests, sims, meta = load(name)
    if repeat == 0:
        return requests, meta
    rng = np.random.default_rng(10_000 * repeat + meta["seed"])
    out = []
    for i, k in enumerate(rng.integers(0, len(sims), len(sims))):
        sim = sims[k]
        measured = {}
        for output, noise in meta["sensor_noise"].items():
            y = float(sim[output])
            std = np.hypot(noise["absolute"], noise["relative"] * y)
            measured[output] = max(float(y + std * rng.standard_normal()), 1e-12)
        out.append({"bridge_id": "paper-23m", "speed_kmh": float(sim["speed_kmh"]),
                    "carbody_mass_kg": float(sim["carbody_mass_kg"]),
                    "passed_at": requests[i]["passed_at"],
                    "client_passage_id": f"r{repeat}-{i}", "measured": measured})
    return out, meta


class Client:
    """Keep-alive JSON client of one server."""

    def __init__(self, port: int) -> None:
        self.http = http.client.HTTPConnection("127.0.0.1", port, timeout=30)

    def call(self, method: str, path: str, body: Any = None) -> Any:
        data = None if body is None else json.dumps(body).encode()
        self.http.request(method, path, body=data,
                          headers={"Content-Type": "application/json"} if data else {})
        resp = self.http.getresponse()
        payload = json.loads(resp.read())
        if resp.status >= 300:
            raise RuntimeError(f"{method} {path}: {resp.status} {payload}")
        return payload


def run_stream(passages: list[dict[str, Any]], trace: bool) -> dict[str, Any]:
    """Feed one stream to a fresh service; states at CHECKS (every passage if ``trace``)."""
    work = Path(tempfile.mkdtemp(prefix="bench-monitoring-"))
    port = free_port()
    proc = start_server(work / "m.db", MODELS, port)
    try:
        client = Client(port)
        ids, states, z = [], {}, []
        for n, p in enumerate(passages, start=1):
            answer = client.call("POST", "/v1/passages", p)
            ids.append(answer["id"])
            z.append(next(r["z"] for r in answer["responses"]
                          if r["name"] == "max_midspan_displacement_m"))
            if trace or n in CHECKS:
                states[n] = client.call("GET", f"{BRIDGE}/state")
        alerts = client.call("GET", f"{BRIDGE}/alerts")
        client.http.close()  # uvicorn's graceful shutdown waits for open connections
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
    return {"ids": ids, "states": states, "alerts": alerts, "z": z}


def update_cost_ms(passages: list[dict[str, Any]], n: int = 500) -> float:
    """Median in-process time of one passage's posterior update, ms."""
    model = Surrogate(MODELS / "paper-23m" / "1")
    monitor = Monitor(None, CusumParams())  # likelihood() never touches the database
    noise = {o: SensorNoise(**n) for o, n in load(NAMES[0])[2]["sensor_noise"].items()}
    items = [MonitoredPassage({"elastic_modulus_pa": 34.5e9, "damping_ratio": 0.02,
                               "carbody_mass_kg": p["carbody_mass_kg"],
                               "speed_kmh": p["speed_kmh"]}, p["measured"], noise)
             for p in passages]
    monitor.likelihood(model, items[:1])
    times = []
    for i in range(n):
        t = time.perf_counter()
        monitor.likelihood(model, [items[i % len(items)]])
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def ingest(passages: list[dict[str, Any]], seconds: float) -> dict[str, dict[str, float]]:
    """POST measured passages at 100 req/s after a warm-up, then the same passages without
    their measured values (the cost without monitoring); latency percentiles, ms."""
    work = Path(tempfile.mkdtemp(prefix="bench-monitoring-ingest-"))
    port = free_port()
    proc = start_server(work / "i.db", MODELS, port)
    try:
        time.sleep(1.0)
        # warm-up: the first measured passage builds the float32 bulk graph (once per process)
        def body(i: int, measured: bool = True) -> bytes:
            p = passages[i % len(passages)]
            drop = {"client_passage_id"} | (set() if measured else {"measured"})
            return json.dumps({k: v for k, v in p.items() if k not in drop}).encode()

        asyncio.run(steady(port, 50.0, 2.0, body))
        return {"measured": asyncio.run(steady(port, 100.0, seconds, body)),
                "plain": asyncio.run(steady(port, 100.0, seconds,
                                            lambda i: body(i, measured=False)))}
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)


def figures(traces: dict[str, dict[str, Any]], metas: dict[str, dict[str, Any]]) -> None:
    """E posterior against the passage count, and the CUSUM statistics, for repeat 0."""
    FIGURES.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(7.5, 4.2))
    ax = fig.add_subplot()
    for (name, trace), colour in zip(traces.items(), ("tab:green", "tab:orange", "tab:red"),
                                     strict=True):
        n = sorted(trace["states"])
        e = [trace["states"][k]["elastic_modulus_pa"] for k in n]
        ax.plot(n, [x["mean"] / 1e9 for x in e], color=colour, label=f"{name}: mean")
        ax.fill_between(n, [x["ci95"][0] / 1e9 for x in e], [x["ci95"][1] / 1e9 for x in e],
                        color=colour, alpha=0.2)
        ax.axhline(metas[name]["true_elastic_modulus_pa"] / 1e9, color=colour, ls="--", lw=0.8)
    ax.set_xlabel("measured passages")
    ax.set_ylabel("E, GPa (posterior mean, 95 % interval; dashed: truth)")
    ax.set_xscale("log")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(FIGURES / "e_posterior.png", dpi=120)

    fig = Figure(figsize=(7.5, 4.2))
    ax = fig.add_subplot()
    params = CusumParams()
    for (name, trace), colour in zip(traces.items(), ("tab:green", "tab:orange", "tab:red"),
                                     strict=True):
        # the statistic before each restart, recomputed from the answers' z; it must end
        # where the service's stored test is
        state, values, alarms = CusumState(), [], []
        for i, z in enumerate(trace["z"], start=1):
            state, crossed = step(state, z, params)
            values.append(crossed[0][1] if crossed and crossed[0][0] == "upper" else state.upper)
            if crossed and crossed[0][0] == "upper":
                alarms.append(i)
        stored = next(t["upper"] for t in trace["states"][len(trace["z"])]["drift_tests"]
                      if t["output"] == "max_midspan_displacement_m")
        assert abs(stored - state.upper) < 1e-9, (name, stored, state.upper)
        n = np.arange(1, 41)
        ax.plot(n, values[:40], color=colour, marker=".", label=name)
        ax.plot([a for a in alarms if a <= 40], [values[a - 1] for a in alarms if a <= 40],
                "v", color=colour, ms=8)
    ax.axhline(params.threshold, color="k", ls="--", lw=0.8, label="threshold h (alarm: v)")
    ax.set_xlabel("measured passages")
    ax.set_ylabel("CUSUM S+ of the displacement z")
    ax.legend(fontsize=8, loc="center right")
    fig.tight_layout()
    fig.savefig(FIGURES / "cusum.png", dpi=120)


def run(args: argparse.Namespace) -> str:
    results: dict[str, list[dict[str, Any]]] = {name: [] for name in NAMES}
    metas: dict[str, dict[str, Any]] = {}
    traces: dict[str, dict[str, Any]] = {}
    for name in NAMES:
        for repeat in range(args.repeats):
            passages, meta = resampled(name, repeat)
            metas[name] = meta
            out = run_stream(passages, trace=repeat == 0)
            results[name].append(out)
            if repeat == 0:
                traces[name] = out
            print(f"{time.strftime('%H:%M:%S')} {name} repeat {repeat}: "
                  f"{len(out['alerts'])} alert(s)", flush=True)
    committed = load(NAMES[1])[0]
    cost = update_cost_ms(committed)
    at_rate = ingest(committed, args.steady_s)
    measured, plain = at_rate["measured"], at_rate["plain"]
    if args.write:
        figures(traces, metas)

    def ok(flag: bool) -> str:
        return "pass" if flag else "FAIL"

    lines = [
        HEADING, "",
        f"Command: `.venv/bin/python benchmarks/bench_monitoring.py --write` "
        f"({time.strftime('%Y-%m-%d')}, shared 2-core machine; {args.repeats} repeats per "
        "stream, each a fresh uvicorn and SQLite file fed 200 measured passages one by one; "
        "repeat 0 is the committed stream, the others resample its car31 simulations with new "
        "2 % sensor noise). Figures: `docs/figures/monitoring/e_posterior.png`, "
        "`docs/figures/monitoring/cusum.png`.", "",
        "Learnt E (posterior mean error against the simulated truth, and how often the 95 % "
        "interval covers it):", "",
        "| stream | passages | median abs error | max abs error | 95 % coverage | "
        "median std/E (statistical; model error) |",
        "|---|---|---|---|---|---|",
    ]
    summary: dict[tuple[str, int], tuple[float, float]] = {}
    for name in NAMES:
        truth = metas[name]["true_elastic_modulus_pa"]
        for n in CHECKS:
            e = [r["states"][n]["elastic_modulus_pa"] for r in results[name]]
            err = np.array([abs(x["mean"] / truth - 1) for x in e])
            cover = np.mean([x["ci95"][0] <= truth <= x["ci95"][1] for x in e])
            summary[(name, n)] = (float(np.median(err)), float(cover))
            lines.append(f"| {name} | {n} | {100 * np.median(err):.2f} % | "
                         f"{100 * err.max():.2f} % | {100 * cover:.0f} % | "
                         f"{100 * np.median([x['std'] / truth for x in e]):.2f} % "
                         f"({100 * np.median([x['statistical_std'] / truth for x in e]):.2f} %; "
                         f"{100 * np.median([x['model_error_std'] / truth for x in e]):.2f} %) |")
    lines += ["", "Learnt damping at 200 passages (truth 0.02 in every stream):", "",
              "| stream | median mean | median std | 95 % coverage | identified |",
              "|---|---|---|---|---|"]
    for name in NAMES:
        d = [r["states"][200]["damping_ratio"] for r in results[name]]
        lines.append(f"| {name} | {np.median([x['mean'] for x in d]):.4f} | "
                     f"{np.median([x['std'] for x in d]):.4f} | "
                     f"{100 * np.mean([x['ci95'][0] <= 0.02 <= x['ci95'][1] for x in d]):.0f} % "
                     f"| {sum(x['identified'] for x in d)}/{len(d)} |")
    false_alarms = sum(len(r["alerts"]) for r in results[NAMES[0]])
    healthy_n = sum(len(r["ids"]) for r in results[NAMES[0]])
    delays = {}
    for name in NAMES[1:]:
        d = []
        for r in results[name]:
            at = [r["ids"].index(a["passage_id"]) + 1 for a in r["alerts"]]
            d.append(min(at) if at else np.inf)  # the first alert of any output
        delays[name] = d
    e_ok = all(summary[(n, 100)][0] <= 0.03 for n in NAMES)
    cov_ok = all(summary[(n, 100)][1] >= 0.9 and summary[(n, 200)][1] >= 0.9 for n in NAMES)
    d90 = float(np.median(delays[NAMES[1]]))
    lines += [
        "", "| figure | measured | target | verdict |", "|---|---|---|---|",
        f"| E error after 100 passages (median, worst stream) | "
        f"{100 * max(summary[(n, 100)][0] for n in NAMES):.2f} % | <= 3 % | {ok(e_ok)} |",
        f"| 95 % interval coverage at 100 and 200 passages (worst stream) | "
        f"{100 * min(min(summary[(n, 100)][1], summary[(n, 200)][1]) for n in NAMES):.0f} % "
        f"| >= 90 % | {ok(cov_ok)} |",
        f"| false alarms on the healthy stream | {false_alarms} in {healthy_n} passages | "
        f"<= 1 per 2000 | {ok(false_alarms <= healthy_n / 2000)} |",
        f"| detection delay, E x 0.9 (median; max) | {d90:.0f}; {max(delays[NAMES[1]]):.0f} "
        f"passages | <= 30 | {ok(d90 <= 30)} |",
        f"| detection delay, E x 0.85 (median; max) | "
        f"{np.median(delays[NAMES[2]]):.0f}; {max(delays[NAMES[2]]):.0f} passages | <= 30 | "
        f"{ok(float(np.median(delays[NAMES[2]])) <= 30)} |",
        f"| posterior update of one passage (in-process, median of 500) | {cost:.2f} ms | "
        f"<= 1 ms | {ok(cost <= 1)} |",
        f"| POST /v1/passages with measured values at 100 req/s, p50 | "
        f"{measured['p50_ms']:.2f} ms | <= 5 ms | {ok(measured['p50_ms'] <= 5)} |",
        f"| same, p99 | {measured['p99_ms']:.2f} ms | (<= 20 ms for plain passages) | "
        f"{ok(measured['p99_ms'] <= 20)} |",
        f"| the same passages without measured values, same server, p50; p99 | "
        f"{plain['p50_ms']:.2f} ms; {plain['p99_ms']:.2f} ms | (context) | - |",
        f"| errors at 100 req/s | {measured['errors'] + plain['errors']} | 0 | "
        f"{ok(measured['errors'] + plain['errors'] == 0)} |",
        "",
    ]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--steady-s", type=float, default=10.0)
    parser.add_argument("--write", action="store_true",
                        help="update docs/benchmarks.md and docs/figures/monitoring/")
    args = parser.parse_args()
    section = run(args)
    print(section)
    if args.write:
        replace_section(HEADING, section)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
