"""/health/ready answers 503 while the passage writer's commits fail (a full database)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient
from sqlalchemy import event

from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN_KEY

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
