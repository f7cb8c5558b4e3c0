"""Model registry: list, get with card, activation (admin), sha256 refusal."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN
from tests.app.modelfactory import build_model
from tests.app.problems import error_of


def test_list_and_get(client: TestClient) -> None:
    listing = client.get("/v1/bridges/paper-23m/models").json()
    assert [(m["version"], m["active"]) for m in listing] == [("1", True)]
    assert listing[0]["card"] is None
    one = client.get("/v1/bridges/paper-23m/models/1").json()
    assert one["card"]["onnx"]["input_name"] == "features"
    assert one["card"]["schema_version"] == 2 and one["gate_passed"] is True
    resp = client.get("/v1/bridges/paper-23m/models/9")
    assert resp.status_code == 404
    assert resp.json()["detail"] == "model paper-23m/9 not found"


def test_activate_swaps_model(make_settings: Callable[..., Settings], models_dir: Path) -> None:
    build_model(models_dir, "paper-23m", "2", n_outputs=2, seed=5)
    with TestClient(create_app(make_settings())) as c:
        before = c.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300}).json()
        assert before["model_version"] == "2", "newest version activated when none is set"
        resp = c.post("/v1/bridges/paper-23m/models/1/activate", headers=ADMIN)
        assert resp.status_code == 200, resp.text
        after = c.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300}).json()
        assert after["model_version"] == "1" and len(after["responses"]) == 6
    with TestClient(create_app(make_settings())) as c:
        again = c.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300}).json()
        assert again["model_version"] == "1", "activation persists across restarts"


def test_failed_or_missing_gate_is_never_auto_activated(
    make_settings: Callable[..., Settings], models_dir: Path
) -> None:
    """A 12-sample-like version 2 with a failed gate (and a 10 without one) stay inactive."""
    build_model(models_dir, "paper-23m", "2", gate="failed")
    build_model(models_dir, "paper-23m", "10", gate=None)
    with TestClient(create_app(make_settings())) as c:
        listing = c.get("/v1/bridges/paper-23m/models").json()
        assert [(m["version"], m["active"], m["gate_passed"], m["activatable"])
                for m in listing] == [("1", True, True, True), ("2", False, False, False),
                                      ("10", False, None, False)]
        assert listing[1]["gate_reasons"] == ["validation set has 12 passages, needs at least 40"]
        body = c.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300}).json()
        assert body["model_version"] == "1", "the newest version with a passed gate serves"
        resp = c.post("/v1/bridges/paper-23m/models/2/activate", headers=ADMIN)
        assert resp.status_code == 409
        assert error_of(resp) == (
            "conflict", "model paper-23m/2 was not activated: its activation gate failed "
                        "(validation set has 12 passages, needs at least 40)")
        resp = c.post("/v1/bridges/paper-23m/models/10/activate", headers=ADMIN)
        assert resp.status_code == 409
        assert resp.json()["detail"] == (
            "model paper-23m/10 was not activated: its card records no activation gate "
            "(no validation campaign was checked)"
        )
        assert c.get("/v1/bridges/paper-23m").json()["active_model_version"] == "1"


def test_only_gated_versions_exist_means_no_active_model(
    make_settings: Callable[..., Settings], tmp_path: Path
) -> None:
    root = tmp_path / "gated-only"
    build_model(root, "paper-23m", "2", gate="failed")
    with TestClient(create_app(make_settings(models_dir=root))) as c:
        assert c.get("/health/ready").status_code == 503
        listing = c.get("/v1/bridges/paper-23m/models").json()
        assert [(m["version"], m["active"]) for m in listing] == [("2", False)]
        resp = c.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300})
        assert resp.status_code == 409 and resp.json()["error"] == "no_active_model"


def test_tampered_model_is_refused_at_activation_and_load(
    make_settings: Callable[..., Settings], models_dir: Path
) -> None:
    path = build_model(models_dir, "paper-23m", "2")
    onnx_file = path / "model.onnx"
    with TestClient(create_app(make_settings())) as c:
        assert c.post("/v1/bridges/paper-23m/models/1/activate", headers=ADMIN).status_code == 200
        onnx_file.write_bytes(onnx_file.read_bytes() + b"\0")
        resp = c.post("/v1/bridges/paper-23m/models/2/activate", headers=ADMIN)
        assert resp.status_code == 422
        assert resp.json()["error"] == "invalid_model"
        assert "differs from the card's" in resp.json()["detail"]
        body = c.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300}).json()
        assert body["model_version"] == "1", "the old model keeps serving"
    active = models_dir / "paper-23m" / "1" / "model.onnx"
    active.write_bytes(active.read_bytes() + b"\0")
    with TestClient(create_app(make_settings())) as c:
        ready = c.get("/health/ready")
        passage = c.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300})
    assert ready.status_code == 503, "tampered active model refused at load"
    assert passage.status_code == 409
    assert passage.json()["detail"] == "bridge 'paper-23m' has no active model loaded"


def test_activation_needs_admin(client: TestClient) -> None:
    resp = client.post("/v1/bridges/paper-23m/models/1/activate")
    assert resp.status_code == 401
    assert error_of(resp) == ("unauthorized", "missing or wrong X-API-Key")
    resp = client.post("/v1/bridges/paper-23m/models/1/activate", headers={"X-API-Key": "no"})
    assert resp.status_code == 401


def test_admin_disabled_without_key(make_settings: Callable[..., Settings]) -> None:
    with TestClient(create_app(make_settings(admin_api_key=None))) as c:
        resp = c.post("/v1/bridges/paper-23m/models/1/activate", headers=ADMIN)
    assert resp.status_code == 503
    assert error_of(resp) == ("admin_disabled", "admin disabled: no ADMIN_API_KEY configured")
