"""A 1000-passage batch is evaluated off the event loop: a real uvicorn keeps answering
/health/live quickly while batches are evaluated."""

from __future__ import annotations

import statistics
import threading
import time
from pathlib import Path

import httpx

from tests.app.test_e2e_uvicorn import free_port, start_server

BATCH = {"passages": [{"bridge_id": "paper-23m", "speed_kmh": 250.0 + i * 0.1}
                      for i in range(1000)]}


def _live_latency_s(http: httpx.Client) -> float:
    start = time.perf_counter()
    assert http.get("/health/live").status_code == 200
    return time.perf_counter() - start


def test_health_stays_fast_during_a_1000_passage_batch(tmp_path: Path, models_dir: Path) -> None:
    port = free_port()
    proc = start_server(tmp_path, models_dir, port)
    try:
        base = f"http://127.0.0.1:{port}"
        with httpx.Client(base_url=base, timeout=30) as http:
            idle = statistics.median(_live_latency_s(http) for _ in range(50))
            done = threading.Event()
            statuses: list[int] = []

            def post_batches() -> None:
                with httpx.Client(base_url=base, timeout=60) as poster:
                    for _ in range(3):
                        statuses.append(poster.post("/v1/passages/batch", json=BATCH).status_code)
                done.set()

            poster = threading.Thread(target=post_batches)
            start = time.perf_counter()
            poster.start()
            busy: list[float] = []
            while not done.is_set():
                busy.append(_live_latency_s(http))
                time.sleep(0.002)
            elapsed = time.perf_counter() - start
            poster.join()
        assert statuses == [201, 201, 201]
        # Share of the batches' time in which /health/live waited 10 idle medians or more:
        # evaluated on the event loop, each batch held it for the whole evaluation (about
        # 200 ms against a 4.5 ms idle median, share near 1); in the thread pool it waits
        # for the GIL, the body's validation and the scheduler only.
        slow = max(10 * idle, 0.02)
        blocked_share = sum(t for t in busy if t > slow) / elapsed
        assert blocked_share < 0.5, (idle, max(busy), blocked_share)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
