"""End to end: a real uvicorn on loopback, kill -9, restart, every acknowledged passage kept."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx

from tests.app.conftest import ADMIN_KEY

REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def launch_server(tmp_path: Path, models_dir: Path, port: int, database_url: str | None = None,
                  workers: int = 1) -> subprocess.Popen[bytes]:
    """``python -m app.cli serve`` on ``port`` (``workers`` uvicorn workers), started, not yet
    ready (:func:`wait_ready`); the database defaults to ``tmp_path/e2e.db``."""
    env = {**os.environ, "DATABASE_URL": database_url or f"sqlite:///{tmp_path / 'e2e.db'}",
           "MODELS_DIR": str(models_dir), "ADMIN_API_KEY": ADMIN_KEY}
    return subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(port),
         "--workers", str(workers)],
        cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )


def start_server(tmp_path: Path, models_dir: Path, port: int, database_url: str | None = None,
                 workers: int = 1) -> subprocess.Popen[bytes]:
    """:func:`launch_server`, returning once the server is ready."""
    proc = launch_server(tmp_path, models_dir, port, database_url, workers)
    wait_ready(proc, port)
    return proc


def wait_ready(proc: subprocess.Popen[bytes], port: int, timeout_s: float = 180) -> None:
    """Wait until the server on ``port`` answers /health/ready 200 (a busy 2-core machine:
    spawned workers import slowly); kill it and fail if it exits or times out first."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health/ready", timeout=1).status_code == 200:
                return
        except httpx.TransportError:
            pass
        assert proc.poll() is None, "server exited during start-up"
        time.sleep(0.1)
    proc.kill()
    raise AssertionError(f"server not ready within {timeout_s:.0f} s")


def test_acknowledged_passages_survive_kill_9(tmp_path: Path, models_dir: Path,
                                              database_url: str) -> None:
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    proc = start_server(tmp_path, models_dir, port, database_url)
    acked: list[str] = []
    stop = threading.Event()

    def post_forever(worker: int) -> None:
        with httpx.Client(base_url=base, timeout=5) as http:
            for i in range(100_000):
                if stop.is_set():
                    return
                body = {"bridge_id": "paper-23m", "speed_kmh": 250 + (i % 100),
                        "client_passage_id": f"w{worker}-{i}"}
                try:
                    resp = http.post("/v1/passages", json=body)
                except httpx.TransportError:
                    return
                if resp.status_code == 201:
                    acked.append(resp.json()["id"])

    threads = [threading.Thread(target=post_forever, args=(w,)) for w in range(4)]
    try:
        for t in threads:
            t.start()
        while len(acked) < 200:
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=10)
        if proc.poll() is None:
            proc.kill()
    proc = start_server(tmp_path, models_dir, port, database_url)
    try:
        stored: set[str] = set()
        cursor = None
        with httpx.Client(base_url=base, timeout=10) as http:
            while True:
                params = {"limit": 1000, **({"cursor": cursor} if cursor else {})}
                page = http.get("/v1/passages", params=params).json()
                stored |= {p["id"] for p in page["items"]}
                cursor = page["next_cursor"]
                if cursor is None:
                    break
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)
    missing = set(acked) - stored
    assert not missing, f"{len(missing)} of {len(acked)} acknowledged passages lost after kill -9"
