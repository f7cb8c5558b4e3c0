"""App factory, lifespan, health, OpenAPI and the error format."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings


def test_live_and_ready(client: TestClient) -> None:
    assert client.get("/health/live").json() == {"status": "live"}
    resp = client.get("/health/ready")
    assert resp.status_code == 200, resp.text
    assert resp.json()["models_loaded"] == 1


def test_ready_is_503_without_a_model(make_settings: Callable[..., Settings], tmp_path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    with TestClient(create_app(make_settings(models_dir=empty))) as c:
        resp = c.get("/health/ready")
    assert resp.status_code == 503
    body = resp.json()
    assert (body["error"], body["detail"], body["status"]) == ("unavailable", "no model loaded",
                                                                503)


def test_openapi_has_an_example_for_every_post_body(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    schemas = spec["components"]["schemas"]
    posts = [(p, op) for p, ops in spec["paths"].items() for m, op in ops.items() if m in
             ("post", "patch")]
    with_body = [(p, op) for p, op in posts if "requestBody" in op]
    assert len(with_body) >= 5, [p for p, _ in with_body]
    for path, op in with_body:
        schema = op["requestBody"]["content"]["application/json"]["schema"]
        refs = [s["$ref"] for s in schema.get("anyOf", [schema]) if "$ref" in s]  # optional body
        name = refs[0].rsplit("/", 1)[-1]
        assert schemas[name].get("examples"), f"{path}: {name} has no example"
    assert client.get("/docs").status_code == 200


def test_unknown_route_uses_error_shape(client: TestClient) -> None:
    resp = client.get("/v1/nothing")
    assert resp.status_code == 404
    assert resp.headers["content-type"] == "application/problem+json"
    body = resp.json()
    assert (body["error"], body["detail"], body["instance"]) == ("not_found", "Not Found",
                                                                  "/v1/nothing")


def test_body_too_large_is_413(make_settings: Callable[..., Settings]) -> None:
    with TestClient(create_app(make_settings(max_body_bytes=2048))) as c:
        resp = c.post("/v1/passages", content=b"{" + b" " * 4000 + b"}",
                      headers={"content-type": "application/json"})
    assert resp.status_code == 413
    assert resp.json()["detail"] == "request body above the allowed 2048 bytes"


def test_malformed_cards_are_logged_and_skipped_at_start_up(
    make_settings: Callable[..., Settings], models_dir: Path, caplog
) -> None:
    good = models_dir / "paper-23m" / "1"
    changes = {
        "2": lambda c: c["features"][0].__setitem__("min", "abc"),
        "3": lambda c: c.__setitem__("description", None),
        "4": lambda c: c["outputs"][0].__setitem__("name", ["max_midspan_displacement_m"]),
        "5": lambda c: c.__setitem__("schema_version", 1),
    }
    for version, change in changes.items():
        bad = models_dir / "paper-23m" / version
        shutil.copytree(good, bad)
        card = json.loads((bad / "card.json").read_text())
        card["version"] = version
        change(card)
        (bad / "card.json").write_text(json.dumps(card))
    nan = models_dir / "paper-23m" / "6"
    shutil.copytree(good, nan)
    text = (nan / "card.json").read_text().replace('"version": "1"', '"version": "6"')
    (nan / "card.json").write_text(text.replace('"description": "', '"skill_x": NaN, "d": "', 1))
    (models_dir / "paper-23m" / "7").mkdir()
    (models_dir / "paper-23m" / "7" / "card.json").write_text("[1, 2")
    with caplog.at_level("ERROR", logger="app.services.models"):
        with TestClient(create_app(make_settings())) as c:
            assert c.get("/health/ready").status_code == 200
            listing = c.get("/v1/bridges/paper-23m/models").json()
            passage = c.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300})
    assert [(m["version"], m["active"]) for m in listing] == [("1", True)]
    assert passage.status_code == 201 and passage.json()["model_version"] == "1"
    refused = [r.getMessage() for r in caplog.records if "model refused" in r.getMessage()]
    assert len(refused) == 6, refused
    assert any("features.0.min: 'abc' is not of type 'number'" in m for m in refused)
    assert any("description: None is not of type 'string'" in m for m in refused)
    assert any("outputs.0.name: ['max_midspan_displacement_m'] is not one of" in m
               for m in refused)
    assert any("card schema_version 1; this service reads version 2" in m for m in refused)
    assert sum("cannot read card" in m for m in refused) == 2, "NaN and broken JSON"
