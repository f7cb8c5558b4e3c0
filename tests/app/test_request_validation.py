"""Request validation across the API: strict JSON types on every request model, the server's
sample cap as a named field (and in OpenAPI), and every answered datetime with an offset."""

from __future__ import annotations

import importlib
import pkgutil
import re
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient
from pydantic import BaseModel

import app.routers
from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN, SHIPPED_MODELS
from tests.app.monitoring.test_api import post_all, stream

PASSAGE = {"bridge_id": "paper-23m", "speed_kmh": 300.0}
EXCEEDANCE = {"bridge_id": "paper-23m", "n_samples": 10_000, "seed": 1}
RELIABILITY = {"bridge_id": "paper-23m", "criterion": "max_midspan_displacement_m",
               "method": "form", "seed": 1}
NEW_BRIDGE = {"id": "strict-b", "name": "Strict", "span_m": 24.0, "elastic_modulus_pa": 3.3e10,
              "damping_ratio": 0.02}


def _models(annotation: Any) -> Iterator[type[BaseModel]]:
    """Pydantic models reachable from a type annotation (unions, lists, dicts, Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        yield annotation
        for field in annotation.model_fields.values():
            yield from _models(field.annotation)
    for arg in getattr(annotation, "__args__", ()):
        yield from _models(arg)


def test_every_request_body_model_is_strict() -> None:
    routers = [importlib.import_module(f"app.routers.{m.name}").router
               for m in pkgutil.iter_modules(app.routers.__path__)]
    bodies = [r.body_field for router in routers for r in router.routes
              if isinstance(r, APIRoute) and r.body_field is not None]
    models = {m for body in bodies for m in _models(body.field_info.annotation)}
    assert {"PassageIn", "PassageBatchIn", "BridgeCreate", "BridgeUpdate", "ExceedanceIn",
            "ReliabilityIn", "SensitivityIn", "RetrainIn", "AdoptIn"} <= {m.__name__
                                                                          for m in models}
    loose = sorted(m.__name__ for m in models
                   if m.model_config.get("strict") is not True
                   or m.model_config.get("extra") != "forbid")
    assert loose == []


#: (method, path, admin, valid body, loose field, loose value, field named in the 422).
LOOSE = [
    ("POST", "/v1/passages", False, PASSAGE, "speed_kmh", True, "speed_kmh"),
    ("POST", "/v1/passages", False, PASSAGE, "speed_kmh", "300", "speed_kmh"),
    ("POST", "/v1/passages", False, PASSAGE, "strict", "yes", "strict"),
    ("POST", "/v1/passages", False, PASSAGE, "passed_at", 1_765_000_000, "passed_at"),
    ("POST", "/v1/exceedance", False, EXCEEDANCE, "quantiles", [False, True], "quantiles.0"),
    ("POST", "/v1/exceedance", False, EXCEEDANCE, "n_samples", 10_000.0, "n_samples"),
    ("POST", "/v1/exceedance", False, EXCEEDANCE, "include_irregularity_scatter", "false",
     "include_irregularity_scatter"),
    ("POST", "/v1/exceedance", False, EXCEEDANCE, "limit", "0.01", "limit"),
    ("POST", "/v1/exceedance", False, EXCEEDANCE, "variables",
     {"speed_kmh": {"distribution": "normal", "mean": "300", "std": 5}},
     "variables.speed_kmh.normal.mean"),
    ("POST", "/v1/reliability", False, RELIABILITY, "strict", "yes", "strict"),
    ("POST", "/v1/reliability", False, RELIABILITY, "years", True, "years"),
    ("POST", "/v1/sensitivity", False, {"bridge_id": "paper-23m", "n_samples": 256},
     "seed", "0", "seed"),
    ("POST", "/v1/bridges", True, NEW_BRIDGE, "span_m", "24", "span_m"),
    ("PATCH", "/v1/bridges/paper-23m", True, {"damping_ratio": 0.021}, "damping_ratio", True,
     "damping_ratio"),
    ("POST", "/admin/retrain", True, {"bridge_id": "paper-23m", "n_samples": 100},
     "activate", "true", "activate"),
    ("POST", "/admin/retrain", True, {"bridge_id": "paper-23m", "n_samples": 100},
     "seed", 1.0, "seed"),
    ("POST", "/v1/bridges/paper-23m/state/adopt", True, {}, "note", 5, "note"),
]


@pytest.mark.parametrize(("method", "path", "admin", "body", "field", "value", "named"), LOOSE)
def test_loose_json_types_are_422_naming_the_field(
    client: TestClient, method: str, path: str, admin: bool, body: dict[str, Any],
    field: str, value: object, named: str,
) -> None:
    resp = client.request(method, path, json={**body, field: value},
                          headers=ADMIN if admin else None)
    assert resp.status_code == 422, resp.text
    assert named in [f["field"] for f in resp.json()["fields"]], resp.text


def test_json_integers_still_pass_for_numbers_and_strings_for_datetimes(
    client: TestClient,
) -> None:
    resp = client.post("/v1/passages", json={**PASSAGE, "speed_kmh": 300, "carbody_mass_kg":
                                             44000, "passed_at": "2026-12-13T08:00:00+01:00"})
    assert resp.status_code == 201, resp.text
    assert resp.json()["passed_at"] == "2026-12-13T07:00:00Z"
    resp = client.post("/v1/exceedance", json={**EXCEEDANCE, "limit": 1, "variables": {
        "speed_kmh": {"distribution": "normal", "mean": 300, "std": 5}}})
    assert resp.status_code == 200, resp.text
    listing = client.get("/v1/passages", params={"since": "2026-12-13T07:00:00Z",
                                                 "limit": "5"})
    assert listing.status_code == 200 and len(listing.json()["items"]) == 1


CAP = 20_000


@pytest.fixture
def capped(make_settings: Callable[..., Settings]) -> Iterator[TestClient]:
    with TestClient(create_app(make_settings(max_exceedance_samples=CAP))) as c:
        yield c


@pytest.mark.parametrize(("path", "body", "field"), [
    ("/v1/exceedance", {**EXCEEDANCE, "n_samples": CAP + 1}, "n_samples"),
    ("/v1/reliability", {**RELIABILITY, "max_evaluations": CAP + 1}, "max_evaluations"),
    ("/v1/sensitivity", {"bridge_id": "paper-23m", "n_samples": 8192}, "n_samples"),
])
def test_sample_cap_is_a_named_field_with_the_cap(
    capped: TestClient, path: str, body: dict[str, Any], field: str
) -> None:
    resp = capped.post(path, json=body)
    assert resp.status_code == 422, resp.text
    fields = resp.json()["fields"]
    assert [f["field"] for f in fields] == [field]
    assert fields[0]["message"].endswith(f"above the allowed maximum {CAP}")


def test_openapi_shows_the_served_sample_cap(capped: TestClient) -> None:
    schemas = capped.get("/openapi.json").json()["components"]["schemas"]
    assert schemas["ExceedanceIn"]["properties"]["n_samples"]["maximum"] == CAP
    assert schemas["ReliabilityIn"]["properties"]["max_evaluations"]["maximum"] == CAP


def test_default_sample_count_follows_a_lower_cap(capped: TestClient) -> None:
    body = {k: v for k, v in EXCEEDANCE.items() if k != "n_samples"}
    resp = capped.post("/v1/exceedance", json=body)
    assert resp.status_code == 200, resp.text
    assert resp.json()["n_samples"] == CAP


#: An RFC 3339 date-time; group 1 is the zone (absent in a naive timestamp).
_DATETIME = re.compile(r"\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}:\d{2}(?:\.\d+)?(Z|[+-]\d{2}:\d{2})?")


def _datetimes(value: Any, where: str = "") -> Iterator[tuple[str, str, str | None]]:
    """(where, text, zone) of every string in a JSON value that is a date-time."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _datetimes(item, f"{where}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _datetimes(item, f"{where}[{i}]")
    elif isinstance(value, str) and (match := _DATETIME.fullmatch(value)):
        yield where, value, match[1]


def _wait_job(c: TestClient, job_id: str) -> dict[str, Any]:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        job = c.get(f"/admin/jobs/{job_id}", headers=ADMIN).json()
        if job["status"] not in ("queued", "running"):
            return job
        time.sleep(0.2)
    raise AssertionError(f"job {job_id} still {job['status']}")


def test_every_datetime_of_a_real_session_has_an_offset(
    make_settings: Callable[..., Settings],
) -> None:
    settings = make_settings(models_dir=SHIPPED_MODELS)
    answers: dict[str, Any] = {}
    with TestClient(create_app(settings)) as c:
        bridge = "/v1/bridges/paper-23m"
        created = c.post("/v1/bridges", json=NEW_BRIDGE, headers=ADMIN)
        assert created.status_code == 201, created.text
        answers["POST /v1/bridges"] = created.json()
        patched = c.patch(bridge, json={"damping_ratio": 0.021}, headers=ADMIN)
        answers["PATCH bridge"] = patched.json()
        passages, _ = stream("e090-n200-seed402")
        answers["batch"] = post_all(c, passages[:20])
        single = c.post("/v1/passages", json={**PASSAGE, "passed_at": "2026-12-13T08:00:00-05:00"})
        answers["POST /v1/passages"] = single.json()
        answers["GET passage"] = c.get(single.headers["location"]).json()
        job = c.post("/admin/retrain", json={"bridge_id": "paper-23m", "n_samples": 100},
                     headers=ADMIN)
        assert job.status_code == 202, job.text
        answers["job"] = _wait_job(c, job.json()["id"])
        alerts = c.get(f"{bridge}/alerts").json()
        assert alerts, "the damaged stream raised no alert"
        answers["ack"] = c.post(f"{bridge}/alerts/{alerts[0]['id']}/acknowledge",
                                json={"note": "checked"}, headers=ADMIN).json()
        answers["adopt"] = c.post(f"{bridge}/state/adopt", json={}, headers=ADMIN).json()
        for path in ["/v1/bridges", bridge, "/v1/bridges/strict-b", f"{bridge}/models",
                     f"{bridge}/models/1", f"{bridge}/state", f"{bridge}/alerts",
                     "/v1/passages", "/admin/jobs"]:
            resp = c.get(path, headers=ADMIN)
            assert resp.status_code == 200, (path, resp.text)
            answers[path] = resp.json()
    found = [d for name, body in answers.items() for d in _datetimes(body, name)]
    names = {where.rsplit(".", 1)[-1] for where, _, _ in found}
    assert {"updated_at", "registered_at", "created_at", "started_at", "finished_at",
            "passed_at", "raised_at", "acknowledged_at"} <= names, names
    assert [(where, text) for where, text, zone in found if zone is None] == []
