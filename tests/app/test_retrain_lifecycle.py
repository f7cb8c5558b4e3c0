"""Retrain jobs that cannot get stuck or be overwritten: dying workers, fenced writes, cancel,
the job list, and retrained versions kept out of the shipped models directory."""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from app.main import create_app
from app.orm import JobRow
from app.services import retrain as retrain_service
from app.settings import Settings
from tests.app.conftest import ADMIN
from tests.app.modelfactory import build_model
from tests.app.proctree import job_tree, wait_gone, worker_of
from tests.app.routers.test_admin import TARGETS, app_with, sql, start, wait_job


def wait_running(client: TestClient, job_id: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while client.get(f"/admin/jobs/{job_id}", headers=ADMIN).json()["status"] != "running":
        assert time.monotonic() < deadline, "worker never started"
        time.sleep(0.05)


@pytest.mark.parametrize(("target", "error"), [
    ("retrain_dies", "worker process exited with code 3 without reporting an outcome"),
    ("retrain_killed", "worker process killed by signal SIGKILL"),
    ("retrain_hangs", "RuntimeError: campaign failed, its pool still busy"),
])
def test_a_dying_worker_ends_failed_and_frees_the_bridge(
    make_settings: Callable[..., Settings], target: str, error: str,
) -> None:
    """os._exit with a pool worker alive, SIGKILL, or an error while the pool still works (the
    old runner waited for that worker's exit for ever, the job stayed running): the job ends
    failed with the reason, the pool process is killed and the next retrain of the bridge is
    accepted."""
    with app_with(make_settings, target) as c:
        job = start(c)
        tree = job_tree(worker_of(os.getpid()), 0 if target == "retrain_killed" else 1)
        done = wait_job(c, job["id"], timeout_s=30)
        assert done["status"] == "failed" and done["error"] == error, done
        assert done["finished_at"] is not None
        assert not wait_gone(tree, 5), "the worker's pool process is left running"
        again = c.post("/admin/retrain", headers=ADMIN,
                       json={"bridge_id": "paper-23m", "n_samples": 100})
        assert again.status_code == 202, again.text


def test_a_worker_stops_once_its_job_is_no_longer_running(
    make_settings: Callable[..., Settings],
) -> None:
    """Another process (a restart) marks the job failed while its worker runs: the worker's
    next write finds the job not running and kills its tree; nothing overwrites the failure
    and nothing is registered or left on disk."""
    settings = make_settings(retrain_target=f"{TARGETS}:retrain_slow")
    with TestClient(create_app(settings)) as c:
        job = start(c, activate=True)
        wait_running(c, job["id"])
        worker = worker_of(os.getpid())
        rt = c.app.state.runtime  # type: ignore[attr-defined]
        with rt.engine.begin() as db:
            db.execute(update(JobRow).where(JobRow.id == job["id"]).values(
                status="failed", error="service restarted", message="failed"))
        assert not wait_gone({worker}, 5), "the worker went on after its job failed"
        time.sleep(1.0)  # the runner records the worker's end
        after = c.get(f"/admin/jobs/{job['id']}", headers=ADMIN).json()
        assert (after["status"], after["error"], after["message"]) == (
            "failed", "service restarted", "failed")
        versions = [m["version"] for m in c.get("/v1/bridges/paper-23m/models").json()]
        assert versions == ["1"]
        assert not (settings.retrained_models_dir / "paper-23m" / job["version"]).exists()


def test_an_outcome_for_a_job_no_longer_running_registers_nothing(
    make_settings: Callable[..., Settings], tmp_path: Path,
) -> None:
    """A finished model reported for a failed job is neither registered nor activated, and
    its directory is removed."""
    settings = make_settings(retrain_target=f"{TARGETS}:retrain_slow")
    with TestClient(create_app(settings)) as c:
        job = start(c, activate=True)
        wait_running(c, job["id"])
        rt = c.app.state.runtime  # type: ignore[attr-defined]
        with rt.engine.begin() as db:
            db.execute(update(JobRow).where(JobRow.id == job["id"]).values(
                status="failed", error="service restarted"))
        model = build_model(settings.retrained_models_dir, "paper-23m", job["version"])
        retrain_service.finish(rt, job["id"], "ok", str(model))
        after = c.get(f"/admin/jobs/{job['id']}", headers=ADMIN).json()
        assert (after["status"], after["error"]) == ("failed", "service restarted")
        assert [m["version"] for m in c.get("/v1/bridges/paper-23m/models").json()] == ["1"]
        assert not model.exists()


def test_cancel_list_location_and_audit(
    make_settings: Callable[..., Settings], caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.INFO, logger="bridgesafe.audit")
    with app_with(make_settings, "retrain_slow") as c:
        resp = c.post("/admin/retrain", json={"bridge_id": "paper-23m", "n_samples": 100},
                      headers=ADMIN)
        assert resp.status_code == 202
        job = resp.json()
        assert resp.headers["location"] == f"/admin/jobs/{job['id']}"
        assert c.get(resp.headers["location"], headers=ADMIN).json()["id"] == job["id"]
        wait_running(c, job["id"])
        tree = job_tree(worker_of(os.getpid()), 0)
        cancelled = c.post(f"/admin/jobs/{job['id']}/cancel", headers=ADMIN)
        assert cancelled.status_code == 200, cancelled.text
        assert cancelled.json()["status"] == "cancelled"
        assert cancelled.json()["finished_at"] is not None
        assert not wait_gone(tree, 5), "the cancelled worker's tree is left running"
        time.sleep(0.5)  # the runner records the worker's end: the job stays cancelled
        assert c.get(f"/admin/jobs/{job['id']}", headers=ADMIN).json()["status"] == "cancelled"
        again = c.post(f"/admin/jobs/{job['id']}/cancel", headers=ADMIN)
        assert again.status_code == 409
        assert again.json()["detail"] == (
            f"job {job['id']} has ended already (cancelled); only a queued or running job "
            "can be cancelled")
        assert c.post("/admin/jobs/" + "0" * 32 + "/cancel", headers=ADMIN).status_code == 404
        assert c.post(f"/admin/jobs/{job['id']}/cancel").status_code == 401

        second = start(c)  # the bridge is free again
        listed = c.get("/admin/jobs", headers=ADMIN).json()
        assert [j["id"] for j in listed] == [second["id"], job["id"]], "newest first"
        only = c.get("/admin/jobs?status=cancelled&bridge_id=paper-23m", headers=ADMIN).json()
        assert [j["id"] for j in only] == [job["id"]]
        assert c.get("/admin/jobs?bridge_id=other", headers=ADMIN).json() == []
        assert [j["id"] for j in c.get("/admin/jobs?limit=1", headers=ADMIN).json()] == [
            second["id"]]
        assert c.get("/admin/jobs?status=lost", headers=ADMIN).status_code == 422
        assert c.get("/admin/jobs").status_code == 401
        assert c.post(f"/admin/jobs/{second['id']}/cancel", headers=ADMIN).status_code == 200
    audited = [getattr(r, "audit", {}) for r in caplog.records]
    events = [(a["event"], a["job_id"]) for a in audited if a.get("event", "").startswith("job.")]
    assert events == [("job.queued", job["id"]), ("job.cancelled", job["id"]),
                      ("job.queued", second["id"]), ("job.cancelled", second["id"])]


def test_retrained_versions_go_to_their_own_directory(
    make_settings: Callable[..., Settings], models_dir: Path, tmp_path: Path,
    caplog: pytest.LogCaptureFixture,
) -> None:
    """The shipped models directory is only read; version numbers continue across both
    directories, and a restart registers both. The outcome is audited."""
    caplog.set_level(logging.INFO, logger="bridgesafe.audit")
    retrained = tmp_path / "retrained"
    build_model(retrained, "paper-23m", "2")
    shipped_before = sorted(str(p.relative_to(models_dir)) for p in models_dir.rglob("*"))
    settings = make_settings(retrained_models_dir=retrained)
    with TestClient(create_app(settings)) as c:
        versions = [m["version"] for m in c.get("/v1/bridges/paper-23m/models").json()]
        assert versions == ["1", "2"], "both directories are scanned"
        job = start(c, activate=True)
        assert job["version"] == "3"
        assert wait_job(c, job["id"])["status"] == "succeeded"
    audited = [getattr(r, "audit", {}) for r in caplog.records]
    assert [a for a in audited if a.get("event") == "job.succeeded"] == [
        {"event": "job.succeeded", "job_id": job["id"], "bridge_id": "paper-23m",
         "version": "3", "error": None}]
    assert (retrained / "paper-23m" / "3" / "card.json").is_file()
    assert sorted(str(p.relative_to(models_dir)) for p in models_dir.rglob("*")) == \
        shipped_before, "nothing written into MODELS_DIR"
    with TestClient(create_app(settings)) as c:
        versions = [m["version"] for m in c.get("/v1/bridges/paper-23m/models").json()]
        assert versions == ["1", "2", "3"]
        assert c.get("/v1/bridges/paper-23m").json()["active_model_version"] == "3"


def test_an_export_left_by_a_job_that_failed_is_not_registered_at_start(
    make_settings: Callable[..., Settings],
) -> None:
    """A worker killed right after its export leaves a version directory; the restart marks
    the job failed and removes that directory instead of registering it."""
    settings = make_settings(retrain_target=f"{TARGETS}:retrain_slow")
    with TestClient(create_app(settings)) as c:
        job = start(c)
        wait_running(c, job["id"])
    build_model(settings.retrained_models_dir, "paper-23m", job["version"])
    assert sql(settings, "SELECT status FROM jobs") == "failed"
    with TestClient(create_app(settings)) as c:
        versions = [m["version"] for m in c.get("/v1/bridges/paper-23m/models").json()]
        assert versions == ["1"]
    assert not (settings.retrained_models_dir / "paper-23m" / job["version"]).exists()
