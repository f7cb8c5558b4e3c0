"""Dashboard benchmark (issue 12): the bridge page with 10 000 stored passages.

Serves the app with ``python -m app.cli serve`` (a real uvicorn in its own process, as
deployed) on a temporary SQLite database with the shipped model of paper-23m (a stand-in
small model if none is exported), stores ``--passages`` passages through
POST /v1/passages/batch (one a minute up to now, every tenth measured), then measures:

1. the server: GET /dashboard/bridges/paper-23m answered, median and max of ``--runs``
   (after one warm-up), and from the page's ``Server-Timing`` the part spent reading the
   passages (``app.dashboard.data.read_passages``, the page's only passage read) and the
   whole handler;
2. the browser: the distribution's headless Chromium (Playwright) from navigation start to
   the load event (every chart is server-drawn SVG, complete at load), median and max;
3. for information: the fleet page, and the reliability section fetched by the page after
   load (first computation, then cached).

Prints a markdown section; ``--write`` replaces the "## Dashboard (issue 12)" section of
docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from report import replace_section  # noqa: E402

from app.dashboard import data  # noqa: E402
from tests.app.dashboard.harness import (  # noqa: E402
    launch,
    now,
    post_passages,
    synthetic_passages,
    watched_page,
)
from tests.app.test_e2e_uvicorn import free_port, wait_ready  # noqa: E402

HEADING = "## Dashboard (issue 12)"
BRIDGE = "paper-23m"


def models_dir(work: Path) -> tuple[Path, str]:
    """The shipped models/ if it holds a version of paper-23m, else a stand-in model."""
    shipped = REPO / "models"
    if any(shipped.glob(f"{BRIDGE}/*/card.json")):
        return shipped, "shipped models/"
    from tests.app.modelfactory import build_model

    build_model(work / "models", BRIDGE, "1")
    return work / "models", "stand-in small model (tests/app/modelfactory.py)"


@contextmanager
def serve(database_url: str, models: Path, work: Path) -> Iterator[str]:
    """``python -m app.cli serve`` (one uvicorn worker, its own process) on a free loopback
    port; yields its base URL once ready, stops it afterwards."""
    port = free_port()
    env = {**os.environ, "DATABASE_URL": database_url, "MODELS_DIR": str(models),
           "RETRAINED_MODELS_DIR": str(work / "retrained")}
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(port)],
        cwd=work, env={**env, "PYTHONPATH": str(REPO)}, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL)
    try:
        wait_ready(proc, port)
        yield f"http://127.0.0.1:{port}"
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)


def timed_get(http: httpx.Client, path: str, runs: int,
              timings: dict[str, list[float]] | None = None) -> list[float]:
    """Seconds per GET of ``path`` (after one warm-up); each must answer 200. The answers'
    ``Server-Timing`` entries (ms) are appended to ``timings`` in seconds, by name."""
    warm = http.get(path)
    assert warm.status_code == 200, f"{path}: {warm.status_code} {warm.text[:500]}"
    out = []
    for _ in range(runs):
        start = time.perf_counter()
        answer = http.get(path)
        out.append(time.perf_counter() - start)
        assert answer.status_code == 200, answer.text[:500]
        if timings is not None:
            for entry in answer.headers["server-timing"].split(","):
                name, _, duration = entry.strip().partition(";dur=")
                timings.setdefault(name, []).append(float(duration) / 1e3)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--passages", type=int, default=10_000)
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--write", action="store_true", help="update docs/benchmarks.md")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-dashboard-") as tmp:
        work = Path(tmp)
        models, source = models_dir(work)
        url = f"sqlite:///{work / 'bench.db'}"
        with serve(url, models, work) as base:
            start = time.perf_counter()
            post_passages(base, synthetic_passages(BRIDGE, args.passages, now(), step_s=60.0,
                                                   measured_every=10))
            seed_s = time.perf_counter() - start
            page = f"/dashboard/bridges/{BRIDGE}"
            with httpx.Client(base_url=base, timeout=300) as http:
                split: dict[str, list[float]] = {}
                server = timed_get(http, page, args.runs, split)
                size = len(http.get(page).content)
                fleet = timed_get(http, "/dashboard", args.runs)
                start = time.perf_counter()
                assert http.get(f"{page}/fragment/reliability").status_code == 200
                reliability_first = time.perf_counter() - start
                reliability_cached = timed_get(http, f"{page}/fragment/reliability", 3)
            timings = browser_times(base + page, args.runs)
    received = [t[0] for t in timings]
    browser_s = [t[1] for t in timings]
    load = os.getloadavg()[0]
    rows = [
        (f"server: bridge page answered ({size / 1e3:.0f} kB of HTML with the SVG)", server,
         "1 s"),
        (f"of it: reading the newest {data.MAX_PLOTTED} passages (`read_passages`, the "
         "answer's Server-Timing)", split["passages"], ""),
        ("of it: the whole page in the server (reads, charts, template; Server-Timing)",
         split["page"], ""),
        ("browser: navigation start to the load event (every chart drawn)", browser_s, "2 s"),
        ("of it: navigation start to the last byte of the HTML", received, ""),
        ("fleet page answered (reads the last 1000 and the last 24 h: 1440 passages)", fleet,
         ""),
        ("reliability section, fetched by the page after load: cached (first: "
         f"{reliability_first:.1f} s)", reliability_cached, ""),
    ]
    table = "\n".join(f"| {what} | {statistics.median(v):.3f} s | {max(v):.3f} s | {bound} |"
                      for what, v, bound in rows)
    section = f"""{HEADING}

`.venv/bin/python benchmarks/bench_dashboard.py --write`: GET /dashboard/bridges/{BRIDGE} with
{args.passages} stored passages of the bridge (stored through POST /v1/passages/batch in
{seed_s:.0f} s, one a minute up to now, every tenth with measured responses; the page plots
the newest {data.MAX_PLOTTED} of the range "all"), `python -m app.cli serve` (one uvicorn
worker) on a SQLite file; the browser is the distribution's headless Chromium driven by
Playwright; model: {source}; {os.cpu_count()} cores, 1-minute load average {load:.1f} at the
end. Median and max of {args.runs} runs after a warm-up.

| what | median | max | bound |
|---|---|---|---|
{table}
"""
    print(section)
    if args.write:
        replace_section(HEADING, section)


def browser_times(url: str, runs: int) -> list[tuple[float, float]]:
    """Seconds from navigation start to the last byte of the HTML and to the load event of
    ``url`` in headless Chromium, one tab navigated again per run after a warm-up; no console error,
    nothing but 127.0.0.1 loaded."""
    from playwright.sync_api import sync_playwright

    out = []
    with sync_playwright() as playwright:
        browser = launch(playwright)
        context = browser.new_context(viewport={"width": 1280, "height": 900})
        page, visit = watched_page(context)  # one tab: its renderer process is started once
        for run in range(runs + 1):
            page.goto(url, wait_until="load")
            timing = page.evaluate("() => { const t = performance.getEntriesByType("
                                   "'navigation')[0]; return [t.responseEnd, t.loadEventEnd]; }")
            page.wait_for_selector("body[data-ready=all]", timeout=300_000)
            visit.check()
            if run:
                out.append((timing[0] / 1000, timing[1] / 1000))
        browser.close()
    return out


if __name__ == "__main__":
    main()
