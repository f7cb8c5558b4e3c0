"""POST /v1/bridges answers 201 with the new bridge's URL in ``Location``."""

from __future__ import annotations

from fastapi.testclient import TestClient

from tests.app.conftest import ADMIN

NEW = {"id": "loc-b", "name": "Located", "span_m": 24.0, "elastic_modulus_pa": 3.3e10,
       "damping_ratio": 0.02}


def test_created_bridge_has_location(client: TestClient) -> None:
    resp = client.post("/v1/bridges", json=NEW, headers=ADMIN)
    assert resp.status_code == 201, resp.text
    assert resp.headers["location"] == "/v1/bridges/loc-b"
    assert client.get(resp.headers["location"]).json() == resp.json()
    again = client.post("/v1/bridges", json=NEW, headers=ADMIN)
    assert again.status_code == 409 and "location" not in again.headers
