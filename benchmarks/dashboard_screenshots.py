"""Screenshots of the dashboard's fleet and bridge pages for README.md (``make
dashboard-figures``).

Serves the app (a real uvicorn in a thread, ``tests/app/dashboard/harness.py``) on a temporary
SQLite database with the shipped model of paper-23m, stores the committed monitoring stream
``models/paper-23m/streams/e090-n200-seed402.jsonl`` (car31 passages of the girder with 0.9 x
its inspected E, measured displacement and deck acceleration; times moved to end now) through
POST /v1/passages/batch, adds a second bridge without a model (POST /v1/bridges), and saves
full-page PNGs of /dashboard and /dashboard/bridges/paper-23m taken in the distribution's
headless Chromium into ``--out`` (explicitly given; nothing else is written).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from datetime import datetime
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from app.settings import Settings  # noqa: E402
from tests.app.dashboard.harness import launch, now, post_passages, serve, watched_page  # noqa: E402

STREAM = REPO / "models" / "paper-23m" / "streams" / "e090-n200-seed402.jsonl"
ADMIN_KEY = "dashboard-screenshots"


def stream_until_now() -> list[dict[str, object]]:
    """The committed stream with its times shifted so the last passage is now."""
    passages = [json.loads(line) for line in STREAM.read_text().splitlines()]
    last = datetime.fromisoformat(str(passages[-1]["passed_at"]))
    shift = now() - last
    for p in passages:
        moved = datetime.fromisoformat(str(p["passed_at"])) + shift
        p["passed_at"] = moved.strftime("%Y-%m-%dT%H:%M:%SZ")
    return passages


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="directory of the PNGs")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="dashboard-figures-") as tmp:
        settings = Settings(database_url=f"sqlite:///{Path(tmp) / 'figures.db'}",  # type: ignore[call-arg]
                            models_dir=REPO / "models", retrained_models_dir=Path(tmp) / "r",
                            admin_api_key=ADMIN_KEY)
        with serve(settings) as base:
            post_passages(base, stream_until_now())
            httpx.post(f"{base}/v1/bridges", headers={"X-API-Key": ADMIN_KEY}, timeout=30, json={
                "id": "girder-31m", "name": "31.5 m box girder (no model yet)", "span_m": 31.5,
                "elastic_modulus_pa": 3.55e10, "damping_ratio": 0.02}).raise_for_status()
            from playwright.sync_api import sync_playwright

            with sync_playwright() as playwright:
                browser = launch(playwright)
                context = browser.new_context(viewport={"width": 1280, "height": 900})
                for name, path in (("fleet", "/dashboard"),
                                   ("bridge", "/dashboard/bridges/paper-23m")):
                    page, visit = watched_page(context)
                    page.goto(base + path, wait_until="load")
                    page.wait_for_selector("body[data-ready=all]", timeout=300_000)
                    visit.check()
                    target = args.out / f"{name}.png"
                    page.screenshot(path=str(target), full_page=True)
                    print(f"{target}: {target.stat().st_size / 1e3:.0f} kB")
                browser.close()


if __name__ == "__main__":
    main()
