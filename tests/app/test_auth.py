"""Authentication: the bootstrap ADMIN_API_KEY, open and required modes, the OpenAPI scheme."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.schemas.keys import KeyCreate
from app.services import keys as key_service
from app.settings import Settings
from tests.app.conftest import ADMIN

PASSAGE = {"bridge_id": "paper-23m", "speed_kmh": 300}
ACTIVATE = "/v1/bridges/paper-23m/models/1/activate"
#: Routes anyone may call whatever REQUIRE_API_KEYS says.
PUBLIC = ("/health/live", "/health/ready", "/docs", "/redoc", "/openapi.json")


@pytest.mark.parametrize("blank", ["   ", "", "\t \n"])
def test_blank_admin_key_disables_admin(make_settings: Callable[..., Settings],
                                        blank: str) -> None:
    """A key of only spaces used to make admin unreachable (401) instead of disabled (503)."""
    settings = make_settings(admin_api_key=blank)
    assert settings.admin_api_key is None
    with TestClient(create_app(settings)) as c:
        resp = c.post(ACTIVATE, headers={"X-API-Key": blank})
        no_key = c.post(ACTIVATE)
    assert resp.status_code == 503 and no_key.status_code == 503
    assert resp.json()["error"] == "admin_disabled"


def test_blank_admin_key_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ADMIN_API_KEY", "   ")
    assert Settings(_env_file=None).admin_api_key is None  # type: ignore[call-arg]
    monkeypatch.setenv("ADMIN_API_KEY", " k ")
    key = Settings(_env_file=None).admin_api_key  # type: ignore[call-arg]
    assert key is not None and key.get_secret_value() == " k ", "a real key is kept as given"


def test_open_mode_still_checks_a_given_key(client: TestClient) -> None:
    assert client.get("/v1/bridges").status_code == 200
    assert client.post("/v1/passages", json=PASSAGE).status_code == 201
    wrong = client.get("/v1/bridges", headers={"X-API-Key": "bsk_guess"})
    assert wrong.status_code == 401
    assert (wrong.json()["error"], wrong.json()["detail"]) == (
        "unauthorized", "missing or wrong X-API-Key")
    ingest = client.post("/admin/keys", json={"name": "s", "scopes": ["ingest"]},
                         headers=ADMIN).json()["key"]
    assert client.get("/v1/bridges", headers={"X-API-Key": ingest}).status_code == 403
    assert client.post(ACTIVATE).status_code == 401, "admin needs an admin key in open mode too"


def test_required_mode_needs_a_key_on_every_route_but_health_and_docs(
    make_settings: Callable[..., Settings],
) -> None:
    with TestClient(create_app(make_settings(require_api_keys=True))) as c:
        for path in PUBLIC:
            assert c.get(path).status_code == 200, path
        for method, path in [("GET", "/v1/bridges"), ("GET", "/v1/passages"),
                             ("GET", "/v1/bridges/paper-23m/speed-limits"),
                             ("POST", "/v1/passages"), ("POST", "/v1/exceedance"),
                             ("POST", "/v1/reliability"), ("GET", "/metrics"),
                             ("GET", "/admin/keys")]:
            resp = c.request(method, path, json={})
            assert resp.status_code == 401, (method, path, resp.text)
        assert c.post("/v1/passages", json=PASSAGE, headers=ADMIN).status_code == 201
        assert c.get("/v1/passages", headers=ADMIN).status_code == 200, "bootstrap: every scope"


def test_stored_admin_key_works_without_the_bootstrap_key(
    make_settings: Callable[..., Settings],
) -> None:
    """Admin is disabled (503) only while no admin credential exists at all."""
    settings = make_settings(admin_api_key=None)
    with TestClient(create_app(settings)) as c:
        assert c.get("/admin/keys").status_code == 503
        with c.app.state.runtime.sessions() as session:  # type: ignore[attr-defined]
            key = key_service.create(session, KeyCreate(name="ops", scopes=["admin"])).key
        assert c.get("/admin/keys", headers={"X-API-Key": key}).status_code == 200
        assert c.get("/admin/keys").status_code == 401
        assert c.get("/admin/keys", headers=ADMIN).status_code == 401


@pytest.mark.parametrize("required", [False, True])
def test_openapi_declares_the_key_scheme_and_each_route_scope(
    make_settings: Callable[..., Settings], required: bool
) -> None:
    """The key is optional (an empty requirement beside it) on ingest and read operations in
    open mode: schemathesis' ignored_auth check holds the service to what the document says."""
    with TestClient(create_app(make_settings(require_api_keys=required))) as c:
        spec = c.get("/openapi.json").json()
    assert spec["components"]["securitySchemes"]["ApiKey"] == {
        "type": "apiKey", "in": "header", "name": "X-API-Key",
        "description": spec["components"]["securitySchemes"]["ApiKey"]["description"],
    }
    ops = {(method.upper(), path): op for path, item in spec["paths"].items()
           for method, op in item.items()}
    expected = {
        ("POST", "/v1/passages"): "ingest", ("POST", "/v1/passages/batch"): "ingest",
        ("GET", "/v1/passages"): "read", ("GET", "/v1/bridges"): "read",
        ("POST", "/v1/exceedance"): "read", ("POST", "/v1/sensitivity"): "read",
        ("GET", "/v1/bridges/{bridge_id}/speed-limits"): "read", ("GET", "/metrics"): "read",
        ("PATCH", "/v1/bridges/{bridge_id}"): "admin", ("POST", "/admin/retrain"): "admin",
        ("POST", "/admin/keys"): "admin", ("DELETE", "/admin/keys/{key_id}"): "admin",
    }
    for route, scope in expected.items():
        optional = [{}] if scope != "admin" and not required else []
        assert ops[route]["security"] == [{"ApiKey": [scope]}, *optional], route
    for (method, path), op in ops.items():
        headers = [p["name"].lower() for p in op.get("parameters", []) if p["in"] == "header"]
        assert "x-api-key" not in headers, (method, path)
        if path.startswith("/health"):
            assert "security" not in op
        else:
            assert op["security"][0].keys() == {"ApiKey"}, (method, path)
