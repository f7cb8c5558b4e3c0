"""Retrain service: recovery of interrupted jobs at start-up, version numbering, migration
0003 (the job's gate result)."""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Callable
from pathlib import Path

from alembic import command
from alembic.config import Config
from fastapi.testclient import TestClient

import app.db
from app.db import make_engine, make_sessionmaker
from app.main import create_app
from app.orm import JobRow, utcnow
from app.services.retrain import next_version
from app.settings import Settings
from tests.app.conftest import ADMIN


def test_job_running_at_crash_is_failed_at_next_start(
    make_settings: Callable[..., Settings],
) -> None:
    settings = make_settings()
    with TestClient(create_app(settings)):
        pass
    sessions = make_sessionmaker(make_engine(settings.database_url))
    with sessions() as session:
        session.add(JobRow(id="a" * 32, bridge_id="paper-23m", status="running", progress=0.4,
                           message="simulating", params={}, version="7", created_at=utcnow()))
        session.commit()
    with TestClient(create_app(settings)) as c:
        job = c.get("/admin/jobs/" + "a" * 32, headers=ADMIN).json()
    assert job["status"] == "failed"
    assert job["error"] == "service stopped while the job was active"
    assert job["progress"] == 0.4


def test_next_version_skips_registered_and_on_disk(
    make_settings: Callable[..., Settings], models_dir: Path
) -> None:
    (models_dir / "paper-23m" / "5").mkdir()
    (models_dir / "paper-23m" / ".campaigns").mkdir()
    settings = make_settings()
    with TestClient(create_app(settings)):
        pass
    sessions = make_sessionmaker(make_engine(settings.database_url))
    with sessions() as session:
        assert next_version(session, models_dir, "paper-23m") == "6"
        assert next_version(session, models_dir, "other") == "1"


#: Code limits (any sane set; the bridge is read back through the service).
LIMITS = {"deflection_ratio": 0.000625, "deck_acceleration_m_s2": 3.5,
          "derailment_coefficient": 0.8, "wheel_unloading_rate": 0.6,
          "carbody_vertical_acceleration_m_s2": 1.3, "carbody_lateral_acceleration_m_s2": 1.0}


def _alembic(url: str) -> Config:
    here = Path(app.db.__file__).resolve().parent
    cfg = Config(str(here / "alembic.ini"))
    cfg.set_main_option("script_location", str(here / "migrations"))
    cfg.set_main_option("sqlalchemy.url", url)
    return cfg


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
