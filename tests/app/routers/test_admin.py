"""POST /admin/retrain and GET /admin/jobs/{id}: request checks, real spawned worker processes,
the real activation gate."""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text

from app.db import make_engine
from app.main import create_app
from app.schemas.models import MAX_RETRAIN_SAMPLES, MIN_RETRAIN_SAMPLES
from app.settings import Settings
from tests.app.conftest import ADMIN, SHIPPED_MODELS

TARGETS = "tests.app.retrainfactory"
PASSAGE = {"bridge_id": "paper-23m", "speed_kmh": 300}


def wait_job(client: TestClient, job_id: str, timeout_s: float = 60.0) -> dict[str, Any]:
    """Poll a job until it leaves queued/running."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = client.get(f"/admin/jobs/{job_id}", headers=ADMIN).json()
        if job["status"] not in ("queued", "running"):
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} still {job['status']} after {timeout_s} s")


def start(client: TestClient, **overrides: Any) -> dict[str, Any]:
    body = {"bridge_id": "paper-23m", "plan": "envelope", "n_samples": 100, "seed": 3,
            **overrides}
    resp = client.post("/admin/retrain", json=body, headers=ADMIN)
    assert resp.status_code == 202, resp.text
    return resp.json()


def app_with(make_settings: Callable[..., Settings], target: str, **overrides: Any) -> TestClient:
    return TestClient(create_app(make_settings(retrain_target=f"{TARGETS}:{target}",
                                               **overrides)))


def sql(settings: Settings, statement: str) -> object:
    """Run one SQL statement on the settings' database (either backend); its first value."""
    engine = make_engine(settings.database_url)
    try:
        with engine.begin() as db:
            result = db.execute(text(statement))
            return result.scalar() if result.returns_rows else None
    finally:
        engine.dispose()


def job_count(settings: Settings) -> int:
    return int(sql(settings, "SELECT count(*) FROM jobs"))  # type: ignore[call-overload]


def test_retrain_registers_and_activates(client: TestClient) -> None:
    job = start(client, activate=True)
    assert job["status"] == "queued" and job["version"] == "2" and job["gate"] is None
    done = wait_job(client, job["id"])
    assert done["status"] == "succeeded", done
    assert done["progress"] == 1.0 and done["error"] is None
    assert done["message"] == "model paper-23m/2 registered and activated"
    card = client.get("/v1/bridges/paper-23m/models/2").json()["card"]
    assert done["gate"] == card["gate"] and done["gate"]["passed"] is True
    assert done["metrics"] == {o["name"]: o["metrics"] for o in card["outputs"]}
    assert client.post("/v1/passages", json=PASSAGE).json()["model_version"] == "2"


def test_request_is_checked_before_any_job_is_created(
    make_settings: Callable[..., Settings],
) -> None:
    settings = make_settings()
    with TestClient(create_app(settings)) as c:
        bad = {
            "plan": ("grid", "plan: Input should be 'table3' or 'envelope'"),
            "n_samples": (MIN_RETRAIN_SAMPLES - 1,
                          f"n_samples: Input should be in [{MIN_RETRAIN_SAMPLES}, "
                          f"{MAX_RETRAIN_SAMPLES}]"),
        }
        for field, (value, detail) in bad.items():
            resp = c.post("/admin/retrain", json={"bridge_id": "paper-23m", field: value},
                          headers=ADMIN)
            assert resp.status_code == 422, resp.text
            assert resp.json()["detail"] == detail
            assert [f["field"] for f in resp.json()["fields"]] == [field]
        above = c.post("/admin/retrain", headers=ADMIN,
                       json={"bridge_id": "paper-23m", "n_samples": MAX_RETRAIN_SAMPLES + 1})
        assert above.status_code == 422 and above.json()["fields"][0]["field"] == "n_samples"
        assert above.json()["detail"] == bad["n_samples"][1]
        unknown = c.post("/admin/retrain", json={"bridge_id": "nowhere"}, headers=ADMIN)
        assert unknown.status_code == 422
        assert unknown.json().items() >= {
            "error": "validation_error",
            "detail": "bridge_id: bridge 'nowhere' not found",
            "fields": [{"field": "bridge_id", "message": "bridge_id: bridge 'nowhere' not found"}],
        }.items()
        schema = c.get("/openapi.json").json()["components"]["schemas"]["RetrainIn"]
        n_samples = schema["properties"]["n_samples"]
        assert (n_samples["minimum"], n_samples["maximum"]) == (
            MIN_RETRAIN_SAMPLES, MAX_RETRAIN_SAMPLES), "OpenAPI states the server's cap"
        assert schema["properties"]["plan"]["enum"] == ["table3", "envelope"]
    assert job_count(settings) == 0, "no job was created"


def test_a_bridge_with_an_invalid_stored_definition_is_refused(
    make_settings: Callable[..., Settings],
) -> None:
    settings = make_settings()
    with TestClient(create_app(settings)):
        pass
    sql(settings, "UPDATE bridges SET area_m2 = -1.0 WHERE id = 'paper-23m'")
    with TestClient(create_app(settings)) as c:
        resp = c.post("/admin/retrain", json={"bridge_id": "paper-23m"}, headers=ADMIN)
    assert resp.status_code == 422
    assert resp.json()["fields"][0]["field"] == "bridge_id"
    assert resp.json()["detail"] == (
        "bridge_id: bridge 'paper-23m' has an invalid definition: area_m2 = -1.0, allowed "
        "(0, 100]; correct it with PATCH /v1/bridges/paper-23m")
    assert job_count(settings) == 0


def test_a_failing_worker_ends_failed_and_the_bridge_can_retrain_again(
    make_settings: Callable[..., Settings],
) -> None:
    with app_with(make_settings, "retrain_failing") as c:
        for _ in range(2):  # the second request is accepted: a failed job is terminal
            done = wait_job(c, start(c, activate=True)["id"])
            assert done["status"] == "failed" and done["gate"] is None
            assert done["error"] == "RuntimeError: simulated campaign failure"
        assert c.post("/v1/passages", json=PASSAGE).json()["model_version"] == "1"
    with app_with(make_settings, "missing_function") as c:
        done = wait_job(c, start(c)["id"])
        assert done["status"] == "failed", "an unimportable target ends failed, not running"
        assert done["error"].startswith("AttributeError: ")
    with app_with(make_settings, "retrain_small") as c:
        done = wait_job(c, start(c)["id"])
        assert done["status"] == "succeeded" and done["version"] == "5", "2-4 were failed jobs"


def test_a_corrupt_model_is_refused_and_the_active_model_kept(
    make_settings: Callable[..., Settings],
) -> None:
    with app_with(make_settings, "retrain_corrupt") as c:
        corrupt = wait_job(c, start(c, activate=True)["id"])
        assert corrupt["status"] == "failed"
        assert corrupt["error"].startswith("model refused: ")
        assert "differs from the card" in corrupt["error"]
        versions = [m["version"] for m in c.get("/v1/bridges/paper-23m/models").json()]
        assert versions == ["1"]
        assert c.post("/v1/passages", json=PASSAGE).json()["model_version"] == "1"


@pytest.fixture
def shipped_models(tmp_path: Path) -> Path:
    """A models/ tree holding a copy of the shipped model paper-23m/1 only."""
    root = tmp_path / "shipped-models"
    shutil.copytree(SHIPPED_MODELS / "paper-23m" / "1", root / "paper-23m" / "1")
    return root


# A rejected job's status and gate are stored like a succeeded job's (both backends:
# test_retrain_registers_and_activates); the gate itself is the same on either.
@pytest.mark.parametrize("backend", ["sqlite"], indirect=True)
def test_a_candidate_failing_the_real_gate_is_rejected(
    make_settings: Callable[..., Settings], shipped_models: Path,
) -> None:
    """40 car31 passages cannot earn activation against the shipped model on 300 fresh ones;
    the rejected job does not block the bridge."""
    with app_with(make_settings, "retrain_tiny", models_dir=shipped_models) as c:
        before = c.post("/v1/passages", json=PASSAGE).json()
        assert before["model_version"] == "1"
        job = start(c, activate=True)
        done = wait_job(c, job["id"], timeout_s=120)
        assert done["status"] == "rejected", done
        assert done["message"] == "rejected by the activation gate"
        gate = done["gate"]
        assert gate["passed"] is False and gate["reasons"], gate
        assert gate["active_model"] == "paper-23m/1", "compared with the bridge's active model"
        n_fresh = gate["validation"]["n_samples"]
        assert n_fresh >= 290, gate["validation"]
        assert gate["active_metrics"]["max_midspan_displacement_m"]["n"] == n_fresh
        assert gate["metrics"]["max_midspan_displacement_m"]["n"] == n_fresh
        assert gate["validation"]["file"] == "envelope-n300-seed102.csv"
        assert done["error"] is None and done["metrics"] is None
        assert not (shipped_models / "paper-23m" / job["version"]).exists(), "nothing written"
        versions = [m["version"] for m in c.get("/v1/bridges/paper-23m/models").json()]
        assert versions == ["1"], "nothing registered"
        assert c.get("/v1/bridges/paper-23m").json()["active_model_version"] == "1"
        after = c.post("/v1/passages", json=PASSAGE).json()
        assert after["model_version"] == "1" and after["responses"] == before["responses"]
        again = start(c)  # 202, not 409: a rejected job is terminal
        assert again["version"] == str(int(job["version"]) + 1)
        cancelled = c.post(f"/admin/jobs/{again['id']}/cancel", headers=ADMIN)
        assert cancelled.json()["status"] == "cancelled", "no second tiny retrain run"


def test_one_retrain_per_bridge_and_interrupted_job_marked_failed(
    make_settings: Callable[..., Settings],
) -> None:
    settings = make_settings(retrain_target=f"{TARGETS}:retrain_slow")
    with TestClient(create_app(settings)) as c:
        job = start(c)
        resp = c.post("/admin/retrain", json={"bridge_id": "paper-23m"}, headers=ADMIN)
        assert resp.status_code == 409
        assert resp.json()["detail"] == (
            f"a retrain of bridge 'paper-23m' is already active (job {job['id']})"
        )
        deadline = time.monotonic() + 30
        while c.get(f"/admin/jobs/{job['id']}", headers=ADMIN).json()["status"] != "running":
            assert time.monotonic() < deadline, "worker never started"
            time.sleep(0.05)
    with TestClient(create_app(settings)) as c:
        stopped = c.get(f"/admin/jobs/{job['id']}", headers=ADMIN).json()
    assert stopped["status"] == "failed"
    assert stopped["error"] == "service stopped during the job"


def test_retrain_auth_and_unknown_job(client: TestClient) -> None:
    resp = client.post("/admin/retrain", json={"bridge_id": "paper-23m"})
    assert resp.status_code == 401
    resp = client.get("/admin/jobs/" + "0" * 32, headers=ADMIN)
    assert resp.status_code == 404
    assert resp.json()["detail"] == f"job '{'0' * 32}' not found"


@pytest.fixture
def dask_cluster() -> Iterator[Any]:
    """A local Dask cluster of 2 worker processes (one thread each)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        yield cluster


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["sqlite"], indirect=True)  # the jobs: on both elsewhere
def test_retrain_through_simcore_retrain_on_a_dask_cluster(
    make_settings: Callable[..., Settings], dask_cluster: Any,
) -> None:
    """The real ``simcore.retrain.retrain`` on cheap passages, its campaigns on the Dask
    cluster named by RETRAIN_DASK_SCHEDULER: the bridge's full inspected definition is
    simulated, the gate passes, the new version is activated."""
    with app_with(make_settings, "retrain_cheap",
                  retrain_dask_scheduler=dask_cluster.scheduler_address) as c:
        resp = c.patch("/v1/bridges/paper-23m", headers=ADMIN,
                       json={"elastic_modulus_pa": 3.0e10, "area_m2": 8.6})
        assert resp.status_code == 200, resp.text
        bridge = resp.json()
        job = start(c, plan="table3", n_samples=MIN_RETRAIN_SAMPLES, seed=4, activate=True)
        progress = []
        deadline = time.monotonic() + 280
        while (now := c.get(f"/admin/jobs/{job['id']}", headers=ADMIN).json())["status"] in (
                "queued", "running"):
            assert time.monotonic() < deadline, now
            progress.append(now["progress"])
            time.sleep(0.2)
        done = now
        assert done["status"] == "succeeded", done
        assert any(0.0 < p < 0.75 for p in progress), "progress advances during the campaign"
        assert progress == sorted(progress)
        assert done["gate"]["passed"] is True and done["gate"]["validation"]["n_samples"] == 40
        assert done["gate"]["active_model"] == "paper-23m/1"
        model = c.get(f"/v1/bridges/paper-23m/models/{job['version']}").json()
        assert model["active"] is True and model["card"]["bridge_id"] == "paper-23m"
        simulated = model["card"]["bridge"]
        for name in ("span_m", "elastic_modulus_pa", "damping_ratio", "area_m2",
                     "inertia_vertical_m4", "extra_mass_kg_m", "track_eccentricity_m"):
            assert simulated[name] == bridge[name], name
        answer = c.post("/v1/passages", json=PASSAGE).json()
        assert answer["model_version"] == job["version"]
    ran = dask_cluster.scheduler.task_prefixes["evaluate_sample"].state_counts
    assert ran["memory"] == MIN_RETRAIN_SAMPLES + 40, "every passage was simulated there"
