"""/health/ready answers 503 while the passage writer's commits fail (a full database)."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path
from typing import Any

import httpx
from fastapi.testclient import TestClient
from sqlalchemy import event

from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN_KEY
from tests.app.test_e2e_uvicorn import REPO, free_port, wait_ready

BODY = {"bridge_id": "paper-23m", "speed_kmh": 300.0}


def test_ready_is_503_while_commits_fail_on_a_full_database(
    tmp_path: Path, models_dir: Path
) -> None:
    settings = Settings(  # type: ignore[call-arg]
        database_url=f"sqlite:///{tmp_path / 'full.db'}", models_dir=models_dir,
        retrained_models_dir=tmp_path / "retrained", admin_api_key=ADMIN_KEY, onnx_threads=1,
    )
    with TestClient(create_app(settings)) as client:
        rt = client.app.state.runtime  # type: ignore[attr-defined]
        assert client.get("/health/ready").status_code == 200
        cap: dict[str, int | None] = {"pages": None}

        def cap_pages(dbapi_conn: Any, _record: Any) -> None:
            if cap["pages"] is not None:  # SQLite answers SQLITE_FULL beyond this size
                dbapi_conn.execute(f"PRAGMA max_page_count = {cap['pages']}")

        event.listen(rt.engine, "connect", cap_pages)
        with rt.engine.connect() as conn:
            cap["pages"] = int(conn.exec_driver_sql("PRAGMA page_count").scalar_one())
        rt.engine.dispose()  # every new connection, the writer's too, sees a full database

        batch = {"passages": [{**BODY, "speed_kmh": 200.0 + i / 10} for i in range(1000)]}
        resp = client.post("/v1/passages/batch", json=batch)
        assert resp.status_code == 503, resp.text
        ready = client.get("/health/ready")
        assert ready.status_code == 503
        assert "full" in ready.text and "commit failed" in ready.text
        assert client.get("/health/ready").status_code == 503, "stays 503 until a commit"

        cap["pages"] = None  # space again
        rt.engine.dispose()
        assert client.post("/v1/passages", json=BODY).status_code == 201
        assert client.get("/health/ready").status_code == 200


def test_ready_follows_a_real_file_size_limit_in_uvicorn(tmp_path: Path, models_dir: Path) -> None:
    """A real server whose files may not grow (RLIMIT_FSIZE set on it from outside, as a full
    disk): posts answer 503 and /health/ready 503 until the limit is lifted and a commit
    succeeds."""
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    env = {**os.environ, "DATABASE_URL": f"sqlite:///{tmp_path / 'fsize.db'}",
           "MODELS_DIR": str(models_dir), "RETRAINED_MODELS_DIR": str(tmp_path / "retrained")}
    serve = ("import signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
             "from app.cli import main; sys.exit(main(sys.argv[1:]))")
    proc = subprocess.Popen(
        [sys.executable, "-c", serve, "serve", "--host", "127.0.0.1", "--port", str(port)],
        cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    unlimited = resource.prlimit(proc.pid, resource.RLIMIT_FSIZE)
    try:
        wait_ready(proc, port)
        with httpx.Client(base_url=base, timeout=30) as http:
            assert http.post("/v1/passages", json=BODY).status_code == 201
            biggest = max(f.stat().st_size for f in tmp_path.glob("fsize.db*"))
            resource.prlimit(proc.pid, resource.RLIMIT_FSIZE, (biggest, unlimited[1]))
            batch = {"passages": [{**BODY, "speed_kmh": 200.0 + i / 10} for i in range(1000)]}
            # a WAL restarted after a checkpoint is rewritten in place: post until it must grow
            answers = []
            while 503 not in answers and len(answers) < 20:
                answers.append(http.post("/v1/passages/batch", json=batch).status_code)
            assert answers[-1] == 503 and set(answers) <= {201, 503}, answers
            assert http.get("/health/ready").status_code == 503
            assert http.get("/health/live").status_code == 200

            resource.prlimit(proc.pid, resource.RLIMIT_FSIZE, unlimited)
            assert http.get("/health/ready").status_code == 503, "until a commit succeeds"
            assert http.post("/v1/passages/batch", json=batch).status_code == 201
            assert http.get("/health/ready").status_code == 200
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_failure_reason_names_no_sql_no_host() -> None:
    import sqlite3

    import psycopg
    from sqlalchemy.exc import DBAPIError, OperationalError

    from app.writer import _failure_reason

    full = OperationalError("INSERT INTO passages VALUES (?)", ("secret",),
                            sqlite3.OperationalError("database or disk is full"))
    assert _failure_reason(full) == "OperationalError: database or disk is full"
    disk = DBAPIError("INSERT INTO passages", {}, psycopg.errors.DiskFull(
        'could not extend file "base/16384/2619" on host "db.internal"'))
    assert _failure_reason(disk) == "DiskFull (SQLSTATE 53100)"
    assert _failure_reason(OSError("boom")) == "OSError"
