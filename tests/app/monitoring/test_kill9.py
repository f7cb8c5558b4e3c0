"""A real uvicorn killed with SIGKILL between two checkpoints of the learnt state: the
restart replays the stored passages after the checkpoint and loses nothing acknowledged."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import httpx
import pytest

from tests.app.conftest import SHIPPED_MODELS
from tests.app.monitoring.test_api import BRIDGE, stream
from tests.app.test_e2e_uvicorn import free_port, start_server


def test_the_learnt_state_survives_kill_9(tmp_path: Path, database_url: str) -> None:
    passages, _ = stream("e090-n200-seed402")
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    proc = start_server(tmp_path, SHIPPED_MODELS, port, database_url)
    try:
        with httpx.Client(base_url=base, timeout=10) as http:
            for p in passages[:70]:  # checkpoint after 50, then 20 only in the passage log
                assert http.post("/v1/passages", json=p).status_code == 201
            before = http.get(f"{BRIDGE}/state").json()
            alerts = http.get(f"{BRIDGE}/alerts").json()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    proc = start_server(tmp_path, SHIPPED_MODELS, port, database_url)
    try:
        with httpx.Client(base_url=base, timeout=10) as http:
            after = http.get(f"{BRIDGE}/state").json()
            assert http.get(f"{BRIDGE}/alerts").json() == alerts and alerts
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    assert after["n_passages"] == before["n_passages"] == 70
    assert after["drift_tests"] == before["drift_tests"]
    for name in ("elastic_modulus_pa", "damping_ratio"):
        assert after[name]["mean"] == pytest.approx(before[name]["mean"], rel=1e-9)
        assert after[name]["std"] == pytest.approx(before[name]["std"], rel=1e-6)
