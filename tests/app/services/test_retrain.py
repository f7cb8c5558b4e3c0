"""Retrain service: recovery of interrupted jobs at start-up, version numbering, migration
0003 (the job's gate result)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from fastapi.testclient import TestClient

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
    make_settings: Callable[..., Settings], models_dir: Path, tmp_path: Path
) -> None:
    """On disk in either directory: the shipped MODELS_DIR and RETRAINED_MODELS_DIR."""
    (models_dir / "paper-23m" / "5").mkdir()
    (models_dir / "paper-23m" / ".campaigns").mkdir()
    retrained = tmp_path / "retrained"
    (retrained / "other" / "8").mkdir(parents=True)
    settings = make_settings()
    with TestClient(create_app(settings)):
        pass
    sessions = make_sessionmaker(make_engine(settings.database_url))
    with sessions() as session:
        assert next_version(session, [models_dir, retrained], "paper-23m") == "6"
        assert next_version(session, [models_dir, retrained], "other") == "9"
        assert next_version(session, [models_dir], "other") == "1"
