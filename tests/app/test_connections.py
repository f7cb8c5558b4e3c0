"""A real uvicorn started by ``python -m app.cli serve``: idle and slow connections (a first or a
later request's head never finished) are closed after REQUEST_HEADER_TIMEOUT_S,
LIMIT_CONCURRENCY caps them, the server keeps answering."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

from tests.app.test_e2e_uvicorn import REPO, free_port, wait_ready

HEADER_TIMEOUT_S = 5.0
LIMIT = 150
IDLE = 200


def _open_fds(pid: int) -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))


def _closed_by_server(sock: socket.socket, wait_s: float) -> bool:
    """True when the server closes ``sock`` within ``wait_s`` (bytes still unread are
    skipped)."""
    deadline = time.monotonic() + wait_s
    while (left := deadline - time.monotonic()) > 0:
        sock.settimeout(left)
        try:
            if sock.recv(4096) == b"":
                return True
        except TimeoutError:
            return False
        except ConnectionResetError:
            return True
    return False


def test_idle_connections_are_closed_and_capped(tmp_path: Path, models_dir: Path) -> None:
    port = free_port()
    env = {**os.environ, "DATABASE_URL": f"sqlite:///{tmp_path / 'conn.db'}",
           "MODELS_DIR": str(models_dir), "RETRAINED_MODELS_DIR": str(tmp_path / "retrained"),
           "REQUEST_HEADER_TIMEOUT_S": str(HEADER_TIMEOUT_S), "LIMIT_CONCURRENCY": str(LIMIT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(port),
         "--workers", "1"],
        cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    base = f"http://127.0.0.1:{port}"
    socks: list[socket.socket] = []
    try:
        wait_ready(proc, port)
        time.sleep(HEADER_TIMEOUT_S + 0.5)  # the probe's keep-alive connection is gone
        fds_before = _open_fds(proc.pid)

        later = socket.create_connection(("127.0.0.1", port), timeout=5)
        later.sendall(b"GET /health/live HTTP/1.1\r\nHost: x\r\n\r\n")
        assert later.recv(4096).startswith(b"HTTP/1.1 200")
        later.sendall(b"GET /health/live HTTP/1.1\r\n")  # a second request, never finished
        socks.append(later)
        for _ in range(IDLE):
            socks.append(socket.create_connection(("127.0.0.1", port), timeout=5))
        slow = socket.create_connection(("127.0.0.1", port), timeout=5)
        slow.sendall(b"GET /health/live HTTP/1.1\r\nHost: x\r\n")  # headers never finished
        socks.append(slow)
        accepted = time.monotonic() + HEADER_TIMEOUT_S - 1
        while _open_fds(proc.pid) < fds_before + IDLE and time.monotonic() < accepted:
            time.sleep(0.05)
        assert _open_fds(proc.pid) >= fds_before + IDLE, "the server holds every idle socket"
        over = httpx.get(f"{base}/health/live", timeout=5)
        assert over.status_code == 503, "more connections than LIMIT_CONCURRENCY"

        closed = [_closed_by_server(s, HEADER_TIMEOUT_S + 3) for s in socks]
        assert all(closed), f"{closed.count(False)} of {len(socks)} sockets still open"
        time.sleep(0.3)
        assert _open_fds(proc.pid) <= fds_before + 2
        assert httpx.get(f"{base}/health/live", timeout=5).status_code == 200
    finally:
        for s in socks:
            s.close()
        proc.terminate()
        proc.wait(timeout=30)
