"""A real uvicorn serving the app in a thread, seeded through the real API, and a headless
Chromium (the distribution's ``/usr/bin/chromium``) driven by Playwright that refuses every
request leaving 127.0.0.1. Used by the dashboard tests, ``benchmarks/bench_dashboard.py`` and
``benchmarks/dashboard_screenshots.py``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import httpx
import uvicorn

from app.main import create_app
from app.settings import Settings
from tests.app.test_e2e_uvicorn import free_port

#: The distribution's Chromium (``make browser`` installs it).
CHROMIUM = Path("/usr/bin/chromium")
#: Hosts a page may load from (the server under test).
LOCAL_HOSTS = {"127.0.0.1"}


@contextmanager
def serve(settings: Settings, timeout_s: float = 120) -> Iterator[str]:
    """Run ``create_app(settings)`` on a free loopback port in a thread; yield its base URL
    once /health/ready answers 200, stop it afterwards."""
    port = free_port()
    config = uvicorn.Config(create_app(settings), host="127.0.0.1", port=port,
                            log_level="warning", access_log=False)
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + timeout_s
    try:
        while True:
            try:
                if httpx.get(f"{base}/health/ready", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if not thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the dashboard test server did not become ready")
            time.sleep(0.05)
        yield base
    finally:
        server.should_exit = True
        thread.join(timeout=30)


def synthetic_passages(bridge_id: str, n: int, end: datetime, step_s: float = 600.0,
                       measured_every: int = 2) -> list[dict[str, Any]]:
    """``n`` passages ``step_s`` apart up to ``end``, speeds 220 to 375 km/h; every
    ``measured_every``-th carries a measured displacement and deck acceleration near the
    synthetic model's trend (tests.app.modelfactory)."""
    out = []
    for i in range(n):
        speed = 220.0 + (i * 37) % 156
        body: dict[str, Any] = {
            "bridge_id": bridge_id, "speed_kmh": speed,
            "passed_at": (end - timedelta(seconds=step_s * (n - 1 - i))).strftime(
                "%Y-%m-%dT%H:%M:%SZ"),
            "client_passage_id": f"seed-{bridge_id}-{i}"}
        if measured_every and i % measured_every == 1:
            factor = (speed / 300.0) ** 2
            body["measured"] = {
                "max_midspan_displacement_m": 1.0e-3 * factor * (1 + 0.03 * (i % 5 - 2)),
                "max_deck_acceleration_m_s2": 1.0 * factor * (1 + 0.1 * (i % 3 - 1))}
        out.append(body)
    return out


def post_passages(base: str, passages: list[dict[str, Any]], batch: int = 1000) -> list[str]:
    """Store ``passages`` through POST /v1/passages/batch; their ids in order."""
    ids = []
    with httpx.Client(base_url=base, timeout=120) as http:
        for start in range(0, len(passages), batch):
            answer = http.post("/v1/passages/batch",
                               json={"passages": passages[start:start + batch]})
            answer.raise_for_status()
            ids += [p["id"] for p in answer.json()["passages"]]
    return ids


def now() -> datetime:
    """The current time, UTC, whole seconds."""
    return datetime.now(UTC).replace(microsecond=0)


@dataclass
class Visit:
    """What a page did in the browser: console errors, requests, refused requests."""

    console_errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)

    def check(self) -> None:
        """No console error, and every request went to 127.0.0.1."""
        assert not self.console_errors, self.console_errors
        assert not self.refused, f"requests leaving 127.0.0.1: {self.refused}"
        assert self.requests and all(urlparse(u).hostname in LOCAL_HOSTS for u in self.requests
                                     if urlparse(u).scheme in ("http", "https"))


def launch(playwright: Any) -> Any:
    """The distribution's headless Chromium (never a downloaded one)."""
    return playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True)


def watched_page(context: Any) -> tuple[Any, Visit]:
    """A new page of ``context`` recording console errors and requests; any request to a
    host other than 127.0.0.1 is aborted and recorded as refused."""
    visit = Visit()
    page = context.new_page()

    def route(r: Any) -> None:
        url = r.request.url
        scheme = urlparse(url).scheme
        if scheme in ("http", "https", "ws", "wss") and urlparse(url).hostname not in LOCAL_HOSTS:
            visit.refused.append(url)
            r.abort()
        else:
            r.continue_()

    page.route("**/*", route)
    page.on("request", lambda req: visit.requests.append(req.url))
    page.on("console", lambda msg: visit.console_errors.append(msg.text)
            if msg.type == "error" else None)
    page.on("pageerror", lambda exc: visit.console_errors.append(str(exc)))
    return page, visit
