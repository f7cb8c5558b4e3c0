"""Alembic: real SQLite databases of older revisions upgrade to head (bridge section, limit
bases, job gate results, std of the inspected E and damping, monitoring, continuous girders)
and downgrade again."""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Callable
from pathlib import Path

import pytest
from alembic import command
from alembic.config import Config
from fastapi.testclient import TestClient

import app.db
from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN

#: These tests write old revisions' rows with sqlite3; tests/app/test_postgres.py runs every
#: migration up and down on PostgreSQL.
pytestmark = pytest.mark.parametrize("backend", ["sqlite"])


def _alembic(url: str) -> Config:
    here = Path(app.db.__file__).resolve().parent
    cfg = Config(str(here / "alembic.ini"))
    cfg.set_main_option("script_location", str(here / "migrations"))
    cfg.set_main_option("sqlalchemy.url", url)
    return cfg


LIMITS = {"deflection_ratio": 0.000625, "deck_acceleration_m_s2": 3.5,
          "derailment_coefficient": 0.8, "wheel_unloading_rate": 0.6,
          "carbody_vertical_acceleration_m_s2": 1.3, "carbody_lateral_acceleration_m_s2": 1.0}


def _insert_0001_bridge(path: Path, bridge_id: str, limits: dict[str, float]) -> None:
    with sqlite3.connect(path) as conn:
        conn.execute(
            "INSERT INTO bridges (id, name, span_m, elastic_modulus_pa, damping_ratio, limits, "
            "active_model_version, created_at, updated_at) VALUES (?, ?, 23.1, 3.3e10, 0.021, ?, "
            "NULL, '2026-12-01 00:00:00.000000', '2026-12-01 00:00:00.000000')",
            (bridge_id, bridge_id, json.dumps(limits)),
        )


def test_upgrade_from_0001_fills_the_paper_section_and_resets_insane_limits(
    tmp_path: Path, make_settings: Callable[..., Settings]
) -> None:
    path = tmp_path / "old.db"
    url = f"sqlite:///{path}"
    command.upgrade(_alembic(url), "0001")
    _insert_0001_bridge(path, "paper-23m", LIMITS)
    _insert_0001_bridge(path, "tiny", {**LIMITS, "deflection_ratio": 1e-320,
                                       "wheel_unloading_rate": 5.0})
    with sqlite3.connect(path) as conn:  # rows referencing bridges (foreign keys)
        conn.execute("INSERT INTO models VALUES ('tiny', '7', '/nowhere', 'x', '{}', "
                     "'2026-12-01 00:00:00.000000')")
        conn.execute("INSERT INTO jobs VALUES ('j1', 'tiny', 'failed', 1.0, '', '{}', '7', "
                     "NULL, 'gone', '2026-12-01 00:00:00.000000', NULL, NULL)")
    command.upgrade(_alembic(url), "head")

    with TestClient(create_app(make_settings(database_url=url))) as client:
        paper = client.get("/v1/bridges/paper-23m").json()
        tiny = client.get("/v1/bridges/tiny").json()
        assert (paper["elastic_modulus_pa"], paper["damping_ratio"]) == (3.3e10, 0.021)
        for bridge in (paper, tiny):
            assert bridge["area_m2"] == 8.494 and bridge["inertia_vertical_m4"] == 6.78
            assert bridge["inertia_lateral_m4"] == 80.296
            assert bridge["torsion_constant_m4"] == 11.5 and bridge["density_kg_m3"] == 2500
            assert bridge["extra_mass_kg_m"] == 16000 and bridge["poisson_ratio"] == 0.2
            assert bridge["track_eccentricity_m"] == 2.5 and bridge["deck_width_m"] == 13.1
            assert bridge["rail_height_above_shear_centre_m"] == 1.3
        assert paper["limits"] == LIMITS, "sane limits are kept"
        assert paper["limit_basis"]["deck_acceleration_m_s2"] == (
            "EN 1990 A2 A2.4.4.2.1: 3.5 m/s² ballasted deck")
        assert tiny["limits"] == {**LIMITS, "deflection_ratio": 0.000625}
        assert tiny["limit_basis"]["deflection_ratio"] == (
            "reset to the code value 0.000625 by migration 0002: stored value 1e-320 outside "
            "[0.0001, 0.01]")
        assert tiny["limit_basis"]["wheel_unloading_rate"].startswith(
            "reset to the code value 0.6 by migration 0002: stored value 5.0 outside")
        resp = client.patch("/v1/bridges/tiny", json={"area_m2": 9.0},
                            headers={"X-API-Key": "test-admin-key"})
        assert resp.status_code == 200 and resp.json()["area_m2"] == 9.0
        assert client.post("/v1/passages", json={"bridge_id": "paper-23m",
                                                 "speed_kmh": 300}).status_code == 201

    with sqlite3.connect(path) as conn:
        columns = {row[1]: row for row in conn.execute("PRAGMA table_info(bridges)")}
    assert columns["area_m2"][3] == 1 and columns["area_m2"][4] == "8.494", (
        "NOT NULL with the paper's value as server default")
    command.downgrade(_alembic(url), "0001")
    with sqlite3.connect(path) as conn:
        names = {row[1] for row in conn.execute("PRAGMA table_info(bridges)")}
    assert "area_m2" not in names and "limit_basis" not in names


def test_upgrade_0002_to_0003_keeps_jobs_and_downgrade_fails_rejected_ones(
    tmp_path: Path, make_settings: Callable[..., Settings]
) -> None:
    path = tmp_path / "old.db"
    url = f"sqlite:///{path}"
    command.upgrade(_alembic(url), "0002")
    with sqlite3.connect(path) as db:
        db.execute("INSERT INTO bridges (id, name, span_m, elastic_modulus_pa, damping_ratio, "
                   "limits, created_at, updated_at) VALUES ('b1', 'b1', 23.1, 3.45e10, 0.02, "
                   "?, '2026-12-01 00:00:00', '2026-12-01 00:00:00')", (json.dumps(LIMITS),))
        db.execute("INSERT INTO jobs VALUES (?, 'b1', 'succeeded', 1.0, 'done', '{}', '2', "
                   "'{}', NULL, '2026-12-01 00:00:00', NULL, NULL)", ("b" * 32,))
    command.upgrade(_alembic(url), "head")
    with TestClient(create_app(make_settings(database_url=url))) as c:
        job = c.get("/admin/jobs/" + "b" * 32, headers=ADMIN).json()
    assert (job["status"], job["gate"], job["version"]) == ("succeeded", None, "2")
    with sqlite3.connect(path) as db:
        db.execute("UPDATE jobs SET status = 'rejected', gate = '{\"passed\": false}'")
    command.downgrade(_alembic(url), "0002")
    with sqlite3.connect(path) as db:
        columns = [row[1] for row in db.execute("PRAGMA table_info(jobs)")]
        status, error = db.execute("SELECT status, error FROM jobs").fetchone()
    assert "gate" not in columns
    assert (status, error) == ("failed", "rejected by the activation gate")


def test_upgrade_0003_to_0004_gives_existing_bridges_the_paper_stds_and_downgrade_drops_them(
    tmp_path: Path, make_settings: Callable[..., Settings]
) -> None:
    path = tmp_path / "old.db"
    url = f"sqlite:///{path}"
    command.upgrade(_alembic(url), "0003")
    with sqlite3.connect(path) as db:
        for bridge_id, modulus, damping in (("paper-23m", 3.45e10, 0.02), ("b1", 3.3e10, 0.021)):
            db.execute("INSERT INTO bridges (id, name, span_m, elastic_modulus_pa, "
                       "damping_ratio, limits, created_at, updated_at) VALUES (?, ?, 23.1, ?, "
                       "?, ?, '2026-12-01 00:00:00', '2026-12-01 00:00:00')",
                       (bridge_id, bridge_id, modulus, damping, json.dumps(LIMITS)))
        db.execute("INSERT INTO models VALUES ('b1', '7', '/nowhere', 'x', '{}', "
                   "'2026-12-01 00:00:00.000000')")  # a row referencing bridges
    command.upgrade(_alembic(url), "0004")

    with sqlite3.connect(path) as db:
        columns = {row[1]: row for row in db.execute("PRAGMA table_info(bridges)")}
        stored = dict(db.execute("SELECT id, elastic_modulus_std_pa FROM bridges").fetchall())
    for name in ("elastic_modulus_std_pa", "damping_ratio_std"):
        assert columns[name][2] == "FLOAT" and columns[name][3] == 1, "NOT NULL"
    assert stored == {"paper-23m": 2.76e9, "b1": 2.64e9}, "0.08 * 3.45e10, 0.08 * 3.3e10"
    with TestClient(create_app(make_settings(database_url=url))) as client:
        paper = client.get("/v1/bridges/paper-23m").json()
        b1 = client.get("/v1/bridges/b1").json()
        # 0.08 * 3.45e10 = 2.76e9, 0.15 * 0.02 = 0.003; 0.08 * 3.3e10 = 2.64e9,
        # 0.15 * 0.021 = 0.00315
        assert (paper["elastic_modulus_std_pa"], paper["damping_ratio_std"]) == (2.76e9, 0.003)
        assert (b1["elastic_modulus_std_pa"], b1["damping_ratio_std"]) == (2.64e9, 0.00315)
        resp = client.patch("/v1/bridges/b1", json={"elastic_modulus_pa": 3.0e10},
                            headers=ADMIN)
        assert resp.status_code == 200, resp.text
        assert resp.json()["elastic_modulus_std_pa"] == 2.64e9, "the migrated std is kept"

    command.downgrade(_alembic(url), "0003")
    with sqlite3.connect(path) as db:
        names = {row[1] for row in db.execute("PRAGMA table_info(bridges)")}
        rows = db.execute("SELECT id, elastic_modulus_pa, damping_ratio FROM bridges "
                          "ORDER BY id").fetchall()
        models = db.execute("SELECT version FROM models WHERE bridge_id = 'b1'").fetchall()
    assert not names & {"elastic_modulus_std_pa", "damping_ratio_std"}
    assert "area_m2" in names and "limit_basis" in names, "0002's columns stay"
    assert rows == [("b1", 3.0e10, 0.021), ("paper-23m", 3.45e10, 0.02)]
    assert models == [("7",)], "rows referencing bridges are kept"


def test_upgrade_0004_to_0005_gives_existing_bridges_the_default_sensor_noise(
    tmp_path: Path, make_settings: Callable[..., Settings]
) -> None:
    path = tmp_path / "old.db"
    url = f"sqlite:///{path}"
    command.upgrade(_alembic(url), "0004")
    with sqlite3.connect(path) as db:
        db.execute("INSERT INTO bridges (id, name, span_m, elastic_modulus_pa, damping_ratio, "
                   "limits, created_at, updated_at) VALUES ('b1', 'b1', 23.1, 3.3e10, 0.021, ?, "
                   "'2026-12-01 00:00:00', '2026-12-01 00:00:00')", (json.dumps(LIMITS),))
    command.upgrade(_alembic(url), "0005")
    with sqlite3.connect(path) as db:
        noise = json.loads(db.execute("SELECT sensor_noise FROM bridges").fetchone()[0])
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert noise["max_midspan_displacement_m"] == {"absolute": 1e-5, "relative": 0.02}
    assert len(noise) == 6
    assert {"drift_tests", "alerts", "state_posteriors", "state_adoptions"} <= tables
    with TestClient(create_app(make_settings(database_url=url))) as client:
        b1 = client.get("/v1/bridges/b1").json()
        assert b1["sensor_noise"]["max_deck_acceleration_m_s2"] == {"absolute": 0.01,
                                                                   "relative": 0.02}
    command.downgrade(_alembic(url), "0004")
    with sqlite3.connect(path) as db:
        names = {row[1] for row in db.execute("PRAGMA table_info(bridges)")}
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        rows = db.execute("SELECT id FROM bridges ORDER BY id").fetchall()
    assert "sensor_noise" not in names and "elastic_modulus_std_pa" in names
    assert not tables & {"drift_tests", "alerts", "state_posteriors", "state_adoptions"}
    assert ("b1",) in rows


def test_upgrade_0009_to_0010_keeps_bridges_single_spans_and_downgrade_refuses_girders(
    tmp_path: Path, make_settings: Callable[..., Settings]
) -> None:
    path = tmp_path / "old.db"
    url = f"sqlite:///{path}"
    command.upgrade(_alembic(url), "0009")
    with sqlite3.connect(path) as db:
        db.execute("INSERT INTO bridges (id, name, span_m, elastic_modulus_pa, damping_ratio, "
                   "limits, created_at, updated_at) VALUES ('b1', 'b1', 24.5, 3.3e10, 0.021, ?, "
                   "'2026-12-01 00:00:00', '2026-12-01 00:00:00')", (json.dumps(LIMITS),))
        db.execute("INSERT INTO models VALUES ('b1', '7', '/nowhere', 'x', '{}', "
                   "'2026-12-01 00:00:00.000000')")  # a row referencing bridges
    command.upgrade(_alembic(url), "0010")
    with sqlite3.connect(path) as db:
        columns = {row[1]: row for row in db.execute("PRAGMA table_info(bridges)")}
        stored = db.execute("SELECT span_m, spans_m FROM bridges WHERE id = 'b1'").fetchone()
    assert columns["spans_m"][3] == 0, "nullable"
    assert stored == (24.5, None), "an existing bridge is a single span"
    with TestClient(create_app(make_settings(database_url=url))) as client:
        b1 = client.get("/v1/bridges/b1").json()
        assert (b1["span_m"], b1["spans_m"]) == (24.5, [24.5])
        assert b1["deflection_limit_m"] == 24.5 * 0.000625
        assert b1["limits_per_span"] == [
            {"span": 1, "span_m": 24.5, "deflection_limit_m": 24.5 * 0.000625}]
        resp = client.post("/v1/bridges", headers=ADMIN, json={
            "id": "girder", "name": "girder", "spans_m": [20.0, 25.0],
            "elastic_modulus_pa": 3.45e10, "damping_ratio": 0.02})
        assert resp.status_code == 201, resp.text
    with sqlite3.connect(path) as db:
        stored = db.execute("SELECT span_m, spans_m FROM bridges WHERE id = 'girder'").fetchone()
        single = db.execute("SELECT spans_m IS NULL FROM bridges WHERE id = 'paper-23m'")
        assert single.fetchone() == (1,), "a single span is stored as SQL NULL, not JSON null"
    assert stored == (45.0, "[20.0, 25.0]"), "span_m holds the length between end supports"

    with pytest.raises(RuntimeError, match="continuous girders are stored .*: girder$"):
        command.downgrade(_alembic(url), "0009")
    with sqlite3.connect(path) as db:
        assert "spans_m" in {row[1] for row in db.execute("PRAGMA table_info(bridges)")}
        db.execute("DELETE FROM bridges WHERE id = 'girder'")
    command.downgrade(_alembic(url), "0009")
    with sqlite3.connect(path) as db:
        names = {row[1] for row in db.execute("PRAGMA table_info(bridges)")}
        rows = db.execute("SELECT id, span_m FROM bridges ORDER BY id").fetchall()
        models = db.execute("SELECT version FROM models WHERE bridge_id = 'b1'").fetchall()
    assert "spans_m" not in names
    assert rows == [("b1", 24.5), ("paper-23m", 23.1)]
    assert models == [("7",)], "rows referencing bridges are kept"
