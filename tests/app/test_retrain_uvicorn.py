"""A real uvicorn running a real campaign retrain (a pool of 2 processes), stopped by SIGTERM or
killed with kill -9: no process of the job outlives the service, and after a restart the job
is failed and nothing was registered."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import httpx

from tests.app.conftest import ADMIN, ADMIN_KEY
from tests.app.proctree import alive, descendants, job_tree, wait_gone, worker_of
from tests.app.test_e2e_uvicorn import REPO, free_port, wait_ready

#: Pool processes of the campaign (``retrainfactory.retrain_long``).
POOL = 2


def serve(tmp_path: Path, models_dir: Path, port: int) -> subprocess.Popen[bytes]:
    """The service on loopback, retraining with ``retrain_long``; ready when it returns."""
    env = {**os.environ, "DATABASE_URL": f"sqlite:///{tmp_path / 'jobs.db'}",
           "MODELS_DIR": str(models_dir), "RETRAINED_MODELS_DIR": str(tmp_path / "retrained"),
           "ADMIN_API_KEY": ADMIN_KEY,
           "RETRAIN_TARGET": "tests.app.retrainfactory:retrain_long"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(port)],
        cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    wait_ready(proc, port)
    return proc


def start_campaign(base: str, server: subprocess.Popen[bytes]) -> tuple[str, set[int]]:
    """Start a retrain; returns its job id and the job's processes once its pool runs."""
    resp = httpx.post(f"{base}/admin/retrain", headers=ADMIN,
                      json={"bridge_id": "paper-23m", "plan": "table3", "n_samples": 100})
    assert resp.status_code == 202, resp.text
    tree = job_tree(worker_of(server.pid), POOL)
    return resp.json()["id"], tree | descendants(server.pid)


def job_row(tmp_path: Path, job_id: str) -> tuple[str, str | None]:
    with sqlite3.connect(tmp_path / "jobs.db") as db:
        status, error = db.execute("SELECT status, error FROM jobs WHERE id = ?",
                                   (job_id,)).fetchone()
    return status, error


def test_sigterm_stops_the_whole_job_tree(tmp_path: Path, models_dir: Path) -> None:
    port = free_port()
    server = serve(tmp_path, models_dir, port)
    try:
        job_id, processes = start_campaign(f"http://127.0.0.1:{port}", server)
        server.send_signal(signal.SIGTERM)
        assert server.wait(timeout=30) in (0, -signal.SIGTERM), "a graceful stop"
        assert not wait_gone(processes, 5), "pool workers or the resource tracker left running"
    finally:
        server.kill()
    assert job_row(tmp_path, job_id) == ("failed", "service stopped during the job")


def test_kill_9_takes_the_worker_down_and_the_restart_registers_nothing(
    tmp_path: Path, models_dir: Path,
) -> None:
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    server = serve(tmp_path, models_dir, port)
    try:
        job_id, processes = start_campaign(base, server)
        server.kill()
        server.wait(timeout=10)
        started = time.monotonic()
        left = wait_gone(processes, 5)
        assert not left, f"processes of the job outlived the service: {sorted(left)}"
        gone_after_s = time.monotonic() - started
        server = serve(tmp_path, models_dir, port)
        job = httpx.get(f"{base}/admin/jobs/{job_id}", headers=ADMIN).json()
        assert job["status"] == "failed", job
        assert job["error"] == "service stopped while the job was active"
        time.sleep(1.0)  # a surviving worker would write its progress over the failure
        assert httpx.get(f"{base}/admin/jobs/{job_id}", headers=ADMIN).json() == job
        models = httpx.get(f"{base}/v1/bridges/paper-23m/models").json()
        assert [m["version"] for m in models] == ["1"]
        assert not (tmp_path / "retrained" / "paper-23m" / job["version"]).exists()
        again = httpx.post(f"{base}/admin/retrain", headers=ADMIN,
                           json={"bridge_id": "paper-23m", "n_samples": 100})
        assert again.status_code == 202, "the failed job does not block the bridge"
        server.send_signal(signal.SIGTERM)
        server.wait(timeout=30)
    finally:
        server.kill()
    assert not alive(processes)
    print(f"job processes gone {gone_after_s:.2f} s after kill -9")
