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
            batch_s: list[float] = []

            def post_batches() -> None:
                with httpx.Client(base_url=base, timeout=60) as poster:
                    for _ in range(3):
                        began = time.perf_counter()
                        statuses.append(poster.post("/v1/passages/batch", json=BATCH).status_code)
                        batch_s.append(time.perf_counter() - began)
                done.set()

            poster = threading.Thread(target=post_batches)
            poster.start()
            busy: list[float] = []
            while not done.is_set():
                busy.append(_live_latency_s(http))
                time.sleep(0.002)
            poster.join()
        assert statuses == [201, 201, 201]
        # Evaluated on the event loop, a batch holds it for its whole evaluation, so one
        # /health/live waits for about half of the batch's round trip (measured 0.50 on a
        # quiet machine with the old code); in the thread pool it waits only for the body's
        # validation and its turns at the GIL (0.24). The bound lies between, as a ratio to
        # the batch's own duration so that the machine's speed cancels.
        longest = max(busy)
        assert longest < 0.36 * statistics.median(batch_s), (idle, longest, batch_s)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
