"""Continuous girders in the bridge registry: ``spans_m`` on POST, read back, the deflection
limit of every span, the passage's displacement limit (the shortest span's), clear 422s, no
retrain, the dashboard."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN
from tests.app.modelfactory import build_model
from tests.app.problems import error_of

BASE = {"name": "Continuous", "elastic_modulus_pa": 3.45e10, "damping_ratio": 0.02}
#: Code deflection ratio L/1600 (TB 10621, the default limit).
RATIO = 1 / 1600


def _post(client: TestClient, bridge_id: str, **fields: Any) -> Any:
    return client.post("/v1/bridges", json={"id": bridge_id, **BASE, **fields}, headers=ADMIN)


@pytest.mark.parametrize("spans", [[23.1, 23.1], [20.0, 32.0, 20.0], [31.5, 24.0]])
def test_a_continuous_girder_is_registered_with_its_limits_per_span(
    client: TestClient, spans: list[float]
) -> None:
    created = _post(client, "viaduct", spans_m=spans)
    assert created.status_code == 201, created.text
    stored = client.get("/v1/bridges/viaduct").json()
    body = created.json()
    assert {k: v for k, v in stored.items() if k != "updated_at"} == {
        k: v for k, v in body.items() if k != "updated_at"}
    assert stored["span_m"] is None and stored["spans_m"] == spans
    # L_k / 1600 per span, left to right (rel. 1e-12: the service multiplies by 0.000625)
    assert [s["span"] for s in stored["limits_per_span"]] == list(range(1, len(spans) + 1))
    assert [s["span_m"] for s in stored["limits_per_span"]] == spans
    for entry, length in zip(stored["limits_per_span"], spans, strict=True):
        assert entry["deflection_limit_m"] == pytest.approx(length / 1600, rel=1e-12)
    assert stored["deflection_limit_m"] == pytest.approx(min(spans) / 1600, rel=1e-12), (
        "the governing (largest) mid-span displacement is held to the smallest span limit")
    assert stored["limit_basis"]["deflection_ratio"] == "TB 10621 / paper: L/1600"
    assert stored["limits"]["deck_acceleration_m_s2"] == 5.0, "the same on every span"
    assert stored["active_model_version"] is None
    listed = {b["id"]: b for b in client.get("/v1/bridges").json()}
    assert listed["viaduct"]["spans_m"] == spans


def test_a_single_span_answer_keeps_its_fields(client: TestClient) -> None:
    paper = client.get("/v1/bridges/paper-23m").json()
    assert paper["span_m"] == 23.1 and paper["spans_m"] == [23.1]
    assert paper["deflection_limit_m"] == 23.1 * RATIO, "as before continuous girders"
    assert paper["limits_per_span"] == [
        {"span": 1, "span_m": 23.1, "deflection_limit_m": 23.1 * RATIO}]


def test_one_entry_spans_m_is_the_same_bridge_as_span_m(client: TestClient) -> None:
    by_span = _post(client, "by-span", span_m=24.0).json()
    by_list = _post(client, "by-list", spans_m=[24.0]).json()
    both = _post(client, "by-both", span_m=24.0, spans_m=[24.0]).json()
    volatile = {"id", "updated_at"}
    for other in (by_list, both):
        assert {k: v for k, v in other.items() if k not in volatile} == {
            k: v for k, v in by_span.items() if k not in volatile}
    assert by_list["span_m"] == 24.0 and by_list["spans_m"] == [24.0]


@pytest.mark.parametrize(("fields", "field", "message"), [
    ({"spans_m": [20.0, 20.0, 20.0, 20.0]}, "spans_m",
     "Input should list 1 to 3 span lengths, not 4"),
    ({"spans_m": []}, "spans_m", "Input should list 1 to 3 span lengths, not 0"),
    ({"spans_m": [20.0, 0]}, "spans_m.1", "Input should be in (0, 200]"),
    ({"spans_m": [250, 20.0]}, "spans_m.0", "Input should be in (0, 200]"),
    ({"spans_m": [20.0, "25"]}, "spans_m.1", "Input should be a valid number"),
    ({"spans_m": 23.1}, "spans_m", "Input should be a valid list"),
    ({"span_m": 24.0, "spans_m": [20.0, 25.0]}, "span_m",
     "the length of a single span; with 2 spans in spans_m give spans_m only (or span_m null)"),
    ({"span_m": 24.0, "spans_m": [25.0]}, "span_m",
     "24.0 disagrees with spans_m = [25.0]; give one of them"),
    ({}, "span_m", "give span_m (one span) or spans_m (1 to 3 spans), each in (0, 200]"),
    ({"span_m": None, "spans_m": None}, "span_m",
     "give span_m (one span) or spans_m (1 to 3 spans), each in (0, 200]"),
])
def test_bad_spans_are_422_naming_the_field(
    client: TestClient, fields: dict[str, Any], field: str, message: str
) -> None:
    resp = _post(client, "bad", **fields)
    assert resp.status_code == 422, resp.text
    assert resp.headers["content-type"] == "application/problem+json"
    assert error_of(resp) == ("validation_error", f"{field}: {message}")
    assert resp.json()["fields"] == [{"field": field, "message": f"{field}: {message}"}]
    assert client.get("/v1/bridges/bad").status_code == 404


def test_spans_are_fixed_at_creation(client: TestClient) -> None:
    _post(client, "viaduct", spans_m=[20.0, 25.0])
    for patch in ({"spans_m": [20.0, 26.0]}, {"span_m": 45.0}):
        resp = client.patch("/v1/bridges/viaduct", json=patch, headers=ADMIN)
        assert resp.status_code == 422
        assert resp.json()["fields"][0]["field"] == next(iter(patch))
    resp = client.patch("/v1/bridges/viaduct", json={"limits": {"deflection_ratio": 0.001}},
                        headers=ADMIN)
    assert resp.status_code == 200, resp.text
    assert [s["deflection_limit_m"] for s in resp.json()["limits_per_span"]] == pytest.approx(
        [0.020, 0.025], rel=1e-12), "20 m and 25 m times 1/1000"
    assert resp.json()["spans_m"] == [20.0, 25.0]


def test_without_a_model_passages_are_409_and_retrain_is_refused(client: TestClient) -> None:
    _post(client, "viaduct", spans_m=[20.0, 25.0])
    resp = client.post("/v1/passages", json={"bridge_id": "viaduct", "speed_kmh": 300})
    assert resp.status_code == 409
    assert error_of(resp) == ("no_active_model", "bridge 'viaduct' has no active model loaded")
    resp = client.post("/admin/retrain", json={"bridge_id": "viaduct"}, headers=ADMIN)
    assert resp.status_code == 422, resp.text
    assert resp.json()["fields"][0]["field"] == "bridge_id"
    assert "continuous girder of 2 spans" in resp.json()["detail"]
    assert client.get("/admin/jobs", headers=ADMIN).json() == [], "no job was queued"


def test_a_passage_is_held_to_the_shortest_span_limit(
    make_settings: Callable[..., Settings], models_dir: Path
) -> None:
    """A model placed under MODELS_DIR for the girder is registered at the next start; the
    displacement's limit is min(L_k) / 1600 = 20 / 1600 m and its basis says so."""
    settings = make_settings()
    with TestClient(create_app(settings)) as client:
        assert _post(client, "viaduct", spans_m=[25.0, 20.0, 25.0]).status_code == 201
    build_model(models_dir, "viaduct", "1")
    with TestClient(create_app(settings)) as client:
        assert client.get("/v1/bridges/viaduct").json()["active_model_version"] == "1"
        resp = client.post("/v1/passages", json={"bridge_id": "viaduct", "speed_kmh": 300})
        assert resp.status_code == 201, resp.text
        paper = client.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300})
    responses = {r["name"]: r for r in resp.json()["responses"]}
    displacement = responses["max_midspan_displacement_m"]
    assert displacement["limit"] == pytest.approx(20.0 / 1600, rel=1e-12)
    assert displacement["utilisation"] == pytest.approx(
        displacement["characteristic_value"] / (20.0 / 1600), rel=1e-12)
    assert displacement["limit_basis"] == (
        "TB 10621 / paper: L/1600; continuous girder of spans 25 + 20 + 25 m: the shortest "
        "span's limit (L = 20 m) against the largest mid-span displacement")
    assert responses["max_deck_acceleration_m_s2"]["limit"] == 5.0
    single = {r["name"]: r for r in paper.json()["responses"]}["max_midspan_displacement_m"]
    assert single["limit"] == 23.1 * RATIO and single["limit_basis"] == "TB 10621 / paper: L/1600"


def test_the_dashboard_shows_the_spans(client: TestClient) -> None:
    _post(client, "viaduct", spans_m=[20.0, 25.0])
    fleet = client.get("/dashboard")
    assert fleet.status_code == 200
    assert "20 + 25 m" in fleet.text and "23.1 m" in fleet.text
    page = client.get("/dashboard/bridges/viaduct")
    assert page.status_code == 200, page.text
    assert "Spans 20 + 25 m" in page.text
    assert "Span 23.1 m" in client.get("/dashboard/bridges/paper-23m").text


def test_every_openapi_example_of_a_new_bridge_is_accepted(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    examples = spec["components"]["schemas"]["BridgeCreate"]["examples"]
    assert any("spans_m" in example for example in examples)
    for example in examples:
        resp = client.post("/v1/bridges", json=example, headers=ADMIN)
        assert resp.status_code == 201, resp.text
