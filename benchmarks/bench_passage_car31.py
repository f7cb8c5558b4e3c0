"""car31 passage speed (issue 13): the default passage on one core, before and after.

The default ``PassageConfig()`` (car31, 8 cars, 300 km/h, German low 1-80 m, iterative to 1 %)
is timed in a child interpreter pinned to one core with single-threaded BLAS: ``run_passage``
in-process, one warm-up, then ``--repeats`` timed runs (wall and CPU time; bridge model,
modes, irregularity, vehicle, iteration and post-processing all included). With
``--baseline DIR`` (a directory holding another version's ``simcore`` package, e.g.
``git archive a21aec5 simcore | tar -x -C /tmp/car31-before``) the two versions are timed in
alternating rounds of the same session, so that the shared machine's load hits both alike, and
their indices are compared. Results go to stdout and, with ``--write``, replace the
"## car31 passage speed (issue 13)" section of docs/benchmarks.md (opt-in, so that
``make bench``, which runs without a baseline, does not drop the recorded before/after).

Usage: ``.venv/bin/python benchmarks/bench_passage_car31.py [--baseline DIR] [--rounds N]
[--repeats N] [--write]``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from report import replace_section

HEADING = "## car31 passage speed (issue 13)"
REPO = Path(__file__).resolve().parents[1]
TARGET_S, GOAL_S = 0.15, 0.10
#: Indices compared between the two versions (relative difference reported).
KEYS = ("max_midspan_displacement_m", "max_midspan_displacement_under_track_m",
        "max_midspan_lateral_displacement_m", "max_deck_acceleration_m_s2",
        "max_wheel_unloading_rate", "max_derailment_coefficient",
        "max_carbody_vertical_acceleration_m_s2", "max_carbody_lateral_acceleration_m_s2",
        "min_wheel_load_n")

TIMING = """
import json, os, sys, time
os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
import simcore
from simcore.config import PassageConfig
from simcore.passage import run_passage
cfg = PassageConfig()
summary = run_passage(cfg).summary()
wall, cpu = [], []
for _ in range(int(sys.argv[1])):
    t0, c0 = time.perf_counter(), time.process_time()
    run_passage(cfg)
    wall.append(time.perf_counter() - t0)
    cpu.append(time.process_time() - c0)
print(json.dumps({"wall_s": wall, "cpu_s": cpu, "simcore": simcore.__file__,
                  "summary": {k: summary[k] for k in json.loads(sys.argv[2])},
                  "iterations": summary["iterations"]}))
"""


def child(tree: Path, repeats: int) -> dict:
    """Time ``repeats`` passages of the ``simcore`` under ``tree`` in a fresh interpreter."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1", "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, "-c", TIMING, str(repeats), json.dumps(KEYS)],
                          check=True, env=env, capture_output=True, text=True, cwd=tree)
    out = json.loads(done.stdout.strip().splitlines()[-1])
    if Path(out["simcore"]).resolve().parent.parent != tree.resolve():
        raise RuntimeError(f"timed {out['simcore']}, not the simcore under {tree}")
    return out


def measure(trees: dict[str, Path], rounds: int, repeats: int) -> dict[str, dict]:
    """Alternate the versions for ``rounds`` rounds; pool every timed run per version."""
    pooled: dict[str, dict] = {name: {"wall_s": [], "cpu_s": []} for name in trees}
    for _ in range(rounds):
        for name, tree in trees.items():
            out = child(tree, repeats)
            pooled[name]["wall_s"] += out["wall_s"]
            pooled[name]["cpu_s"] += out["cpu_s"]
            pooled[name]["summary"] = out["summary"]
            pooled[name]["iterations"] = out["iterations"]
    return pooled


def _ms(values: list[float]) -> str:
    return f"{1e3 * statistics.median(values):.0f} ms"


def section(results: dict[str, dict], baseline: Path | None, rounds: int, repeats: int,
            load: str) -> str:
    """Markdown section with the figures."""
    now = results["current"]
    command = ".venv/bin/python benchmarks/bench_passage_car31.py"
    if baseline is not None:
        command += f" --baseline {baseline}"
    command += f" --rounds {rounds} --repeats {repeats} --write"
    med = statistics.median(now["wall_s"])
    verdict = "pass" if med <= TARGET_S else "**miss**"
    lines = [
        HEADING, "",
        f"Command: `{command}` ({datetime.date.today()}, shared 2-core machine, load average "
        f"{load} at the start; every version timed in {rounds} alternating rounds of "
        f"{repeats} runs after a warm-up, in a child pinned to one core with single-threaded "
        "BLAS; medians over all runs).", "",
        "| version | median wall | median CPU | best wall | bridge runs |",
        "|---|---|---|---|---|",
    ]
    for name, res in results.items():
        lines.append(f"| {name} | {_ms(res['wall_s'])} | {_ms(res['cpu_s'])} | "
                     f"{1e3 * min(res['wall_s']):.0f} ms | {res['iterations']} |")
    lines += ["", f"Target <= {1e3 * TARGET_S:.0f} ms (goal {1e3 * GOAL_S:.0f} ms): {verdict} "
              f"at the median wall time of this session."]
    if "before" in results:
        before = results["before"]
        ratio_wall = statistics.median(before["wall_s"]) / med
        ratio_cpu = statistics.median(before["cpu_s"]) / statistics.median(now["cpu_s"])
        worst = max(abs(now["summary"][k] / before["summary"][k] - 1) for k in KEYS)
        lines += ["", f"Speed-up (before / after, same session): {ratio_wall:.2f}x wall, "
                  f"{ratio_cpu:.2f}x CPU. Largest relative difference of the indices "
                  f"({', '.join(KEYS)}): {worst:.1e}."]
    return "\n".join(lines) + "\n"


def main() -> None:
    """Measure, print and record."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, help="directory holding the 'before' simcore")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--write", action="store_true", help="record in docs/benchmarks.md")
    args = parser.parse_args()
    trees = {"current": REPO}
    if args.baseline is not None:
        if not (args.baseline / "simcore" / "__init__.py").is_file():
            parser.error(f"{args.baseline} holds no simcore package")
        trees = {"before": args.baseline, "current": REPO}
    load = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    results = measure(trees, args.rounds, args.repeats)
    text = section(results, args.baseline, args.rounds, args.repeats, load)
    print(text)
    if args.write:
        replace_section(HEADING, text)


if __name__ == "__main__":
    main()
