"""One seeded server and one headless Chromium for every dashboard test of a session."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest

from app.settings import Settings
from tests.app.conftest import ADMIN, ADMIN_KEY
from tests.app.dashboard.harness import (
    CHROMIUM,
    launch,
    now,
    post_passages,
    serve,
    synthetic_passages,
)
from tests.app.modelfactory import build_model

#: Passages seeded on the bridge with a model (every second one measured).
N_SEEDED = 120
#: A bridge without any model: its sections must say so instead of failing.
EMPTY_BRIDGE = "girder-empty"


@dataclass
class Seeded:
    """The running server and what was stored through its API."""

    base: str
    passage_ids: list[str]
    api: httpx.Client
    job_id: str
    models: Path


@pytest.fixture(params=["sqlite"])
def backend(request: pytest.FixtureRequest) -> str:
    """SQLite only here: the dashboard reads through the same services on every backend, and
    the key lookups it relies on are tested on both in tests/app/test_auth.py."""
    return str(request.param)


@pytest.fixture(scope="package")
def seeded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Seeded]:
    """A uvicorn (thread) on a fresh SQLite database with the small test model of
    paper-23m in two versions (2 active), 120 passages over the last 20 h stored through
    POST /v1/passages/batch, a second bridge without a model (POST /v1/bridges) and a running
    retrain job (POST /admin/retrain, :mod:`tests.app.dashboard.paced`)."""
    root = tmp_path_factory.mktemp("dashboard")
    models = root / "models"
    build_model(models, "paper-23m", "1")
    build_model(models, "paper-23m", "2", seed=1)
    settings = Settings(database_url=f"sqlite:///{root / 'dashboard.db'}", models_dir=models,
                        retrained_models_dir=root / "retrained", admin_api_key=ADMIN_KEY,
                        retrain_target="tests.app.dashboard.paced:retrain_paced",
                        onnx_threads=1)  # type: ignore[call-arg]
    with serve(settings) as base:
        ids = post_passages(base, synthetic_passages("paper-23m", N_SEEDED, now()))
        with httpx.Client(base_url=base, timeout=120) as api:
            api.post("/v1/bridges", headers=ADMIN, json={
                "id": EMPTY_BRIDGE, "name": "Girder without a model", "span_m": 31.5,
                "elastic_modulus_pa": 3.3e10, "damping_ratio": 0.02}).raise_for_status()
            job = api.post("/admin/retrain", headers=ADMIN, json={
                "bridge_id": "paper-23m", "n_samples": 100, "seed": 5})
            job.raise_for_status()
            yield Seeded(base, ids, api, job.json()["id"], models)


@pytest.fixture(scope="package")
def browser() -> Iterator[Any]:
    """The distribution's headless Chromium, one for these tests. Package scope, not session:
    Playwright's sync API keeps an event loop running in the thread, and any later test of
    the same worker calling ``asyncio.run`` would fail."""
    if not CHROMIUM.exists():
        pytest.fail(f"{CHROMIUM} missing: run `make browser` (Debian package chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = launch(playwright)
        yield chromium
        chromium.close()


@pytest.fixture
def context(browser: Any) -> Iterator[Any]:
    """A fresh browser context (no cookies) per test."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    yield ctx
    ctx.close()


def screenshot(page: Any, directory: Path, name: str) -> Path:
    """A full-page PNG of ``page`` under ``directory`` (a test's tmp_path)."""
    path = directory / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    assert path.stat().st_size > 10_000
    return path
