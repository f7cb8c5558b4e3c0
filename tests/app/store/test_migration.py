"""Migration 0007 on a database written in the 0006 layout (a JSON answer per passage): every
stored answer comes back byte for byte from the compact layout, an answer of an older shape is
kept verbatim, the sequence continues, and a downgrade gives the JSON answers back. Migration
0008 fills the hourly rollup from the stored passages, 0009 the daily one from the hourly."""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

import pytest
import sqlalchemy as sa
from alembic import command
from fastapi.testclient import TestClient

from app import passage_rollup
from app.main import create_app
from app.passage_codec import answer_json
from app.settings import Settings
from tests.app.conftest import new_database_url
from tests.app.test_migrations import _alembic

OLD_PASSAGES = sa.table(
    "passages", sa.column("seq", sa.Integer()), sa.column("id", sa.String()),
    sa.column("bridge_id", sa.String()), sa.column("passed_at", sa.DateTime(timezone=True)),
    sa.column("verdict", sa.String()), sa.column("client_passage_id", sa.String()),
    sa.column("request_sha256", sa.String()), sa.column("answer", sa.JSON()),
    sa.column("created_at", sa.DateTime(timezone=True)))


def _served(make_settings: Callable[..., Settings]) -> list[dict[str, Any]]:
    """Answers of the current service (the shapes the 0006 layout stored)."""
    with TestClient(create_app(make_settings())) as client:
        resp = client.post("/v1/passages/batch", json={"passages": [
            {"bridge_id": "paper-23m", "speed_kmh": 300.0, "client_passage_id": "a"},
            {"bridge_id": "paper-23m", "speed_kmh": 590.0},
            {"bridge_id": "paper-23m", "speed_kmh": 280.0,
             "measured": {"max_deck_acceleration_m_s2": 0.8}}]})
        assert resp.status_code == 201, resp.text
        return list(resp.json()["passages"])


def test_0006_rows_upgrade_byte_for_byte_and_downgrade(
    request: pytest.FixtureRequest, backend: str, tmp_path: Path,
    make_settings: Callable[..., Settings],
) -> None:
    served = _served(make_settings)
    legacy = {**served[0], "id": "f" * 32, "client_passage_id": None}
    del legacy["anomalies"], legacy["monitored"]  # an answer from before migration 0005
    answers = [*served, legacy]
    url = new_database_url(request, backend, tmp_path, "old.db", migrated=False)
    if backend == "sqlite":
        (tmp_path / "db").mkdir(exist_ok=True)
    cfg = _alembic(url.replace("%", "%%"))
    command.upgrade(cfg, "0006")
    engine = sa.create_engine(url)
    with engine.begin() as conn:
        conn.execute(sa.insert(OLD_PASSAGES), [{
            "seq": 10 + i, "id": a["id"], "bridge_id": a["bridge_id"],
            "passed_at": datetime.fromisoformat(a["passed_at"]), "verdict": a["verdict"],
            "client_passage_id": a["client_passage_id"],
            "request_sha256": "ab" * 32 if a["client_passage_id"] else "", "answer": a,
            "created_at": datetime.fromisoformat(a["created_at"])} for i, a in enumerate(answers)])
    command.upgrade(cfg, "head")
    with TestClient(create_app(make_settings(database_url=url))) as client:
        for a in answers:
            assert client.get(f"/v1/passages/{a['id']}").content == answer_json(a)
        listed = client.get("/v1/passages").json()["items"]
        assert [answer_json(x) for x in listed] == [answer_json(a) for a in answers]
        new = client.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 301.0})
        assert new.status_code == 201
        last = client.get("/v1/passages", params={"order": "desc", "limit": 1}).json()
        assert last["items"][0]["id"] == new.json()["id"], "the sequence continues after 13"
    with engine.connect() as conn:
        detail_versions = {r.id: r.detail[0] for r in conn.execute(
            sa.text("SELECT id, detail FROM passages"))}
    assert detail_versions[legacy["id"]] == 0 and detail_versions[served[0]["id"]] == 1
    command.downgrade(cfg, "0006")
    with engine.connect() as conn:
        back = {r.id: r.answer for r in conn.execute(sa.select(OLD_PASSAGES))}
        hashes = {r.id: r.request_sha256 for r in conn.execute(sa.select(OLD_PASSAGES))}
    engine.dispose()
    for a in answers:
        assert answer_json(back[a["id"]]) == answer_json(a)
    assert hashes[served[0]["id"]] == "ab" * 32 and hashes[served[1]["id"]] == ""



def test_0008_and_0009_fill_the_rollups_of_0007_passages_and_downgrade(
    make_settings: Callable[..., Settings],
) -> None:
    """Passages stored by the service, the database downgraded to 0007 (the rollups gone),
    upgraded again: migration 0008 fills the hourly rollups from the passages and 0009 the
    daily ones from the hourly, equal, byte for byte, to those the writer had kept (also
    after a downgrade to 0008 alone), and the summary answers as before."""
    settings = make_settings()
    window = {"bucket": "hour", "since": "2026-03-01T00:00:00Z", "until": "2026-03-02T00:00:00Z"}
    with TestClient(create_app(settings)) as client:
        for minutes in range(0, 600, 7):
            resp = client.post("/v1/passages/batch", json={"passages": [
                {"bridge_id": "paper-23m", "speed_kmh": 200.0 + minutes / 3 + k,
                 "passed_at": f"2026-03-01T{minutes // 60:02d}:{minutes % 60:02d}:{k:02d}Z",
                 **({"measured": {"max_deck_acceleration_m_s2": 0.5 + minutes / 1000}}
                    if k else {})} for k in range(2)]})
            assert resp.status_code == 201, resp.text
        summary = client.get("/v1/bridges/paper-23m/summary", params=window).json()
    assert sum(b["passages"] for b in summary["buckets"]) == 2 * len(range(0, 600, 7))
    engine = sa.create_engine(settings.database_url)
    try:
        with engine.connect() as conn:
            kept = [passage_rollup.stored(conn, level=level)
                    for level in (passage_rollup.HOURLY, passage_rollup.DAILY)]
        cfg = _alembic(settings.database_url.replace("%", "%%"))
        command.downgrade(cfg, "0008")
        assert "passage_rollups_daily" not in sa.inspect(engine).get_table_names()
        command.upgrade(cfg, "head")
        with engine.connect() as conn:
            assert passage_rollup.stored(conn, level=passage_rollup.DAILY) == kept[1]
        command.downgrade(cfg, "0007")
        assert "passage_rollups" not in sa.inspect(engine).get_table_names()
        command.upgrade(cfg, "head")
        with engine.connect() as conn:
            assert [passage_rollup.stored(conn, level=level) for level in (
                passage_rollup.HOURLY, passage_rollup.DAILY)] == kept
    finally:
        engine.dispose()
    assert len(kept[0]) == 10 and len(kept[1]) == 1
    with TestClient(create_app(settings)) as client:
        assert client.get("/v1/bridges/paper-23m/summary", params=window).json() == summary
