"""The compact passage layout gives back every acknowledged answer byte for byte: on an
idempotent replay, GET by id, in listings and CSV, for answers of every shape (measured,
anomalies, out-of-domain warnings, each verdict)."""

from __future__ import annotations

import json
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.passage_codec import CodecError, answer_json, decode, encode
from tests.app.passagefactory import answer

#: Passage requests giving answers of different shapes on the small test model.
BODIES: list[dict[str, Any]] = [
    {"speed_kmh": 300.0},
    {"speed_kmh": 250.5, "carbody_mass_kg": 41000.0, "passed_at": "2026-03-01T12:00:00+05:30"},
    {"speed_kmh": 280.0, "measured": {"max_deck_acceleration_m_s2": 0.9,
                                      "max_midspan_displacement_m": 0.0007}},
    {"speed_kmh": 310.0, "measured": {"max_deck_acceleration_m_s2": 80.0}},  # an anomaly
    {"speed_kmh": 590.0},  # outside the validated domain: unknown, with warnings
    {"speed_kmh": 300.0, "elastic_modulus_pa": 3.1e10, "damping_ratio": 0.03},
    {"speed_kmh": 300.0, "passed_at": "2026-01-01T00:00:00Z"},  # no microseconds
]


def test_every_answer_comes_back_byte_for_byte(client: TestClient) -> None:
    first: dict[str, bytes] = {}
    for i, body in enumerate(BODIES):
        request = {"bridge_id": "paper-23m", "client_passage_id": f"replay-{i}", **body}
        created = client.post("/v1/passages", json=request)
        assert created.status_code == 201, created.text
        first[created.json()["id"]] = created.content
        replay = client.post("/v1/passages", json=request)
        assert replay.status_code == 200
        assert replay.content == created.content, f"replay of body {i} changed"
    shapes = {(a["verdict"], bool(a["warnings"]), bool(a["anomalies"]), a["monitored"])
              for a in (json.loads(c) for c in first.values())}
    assert len(shapes) >= 4, f"too few answer shapes tested: {shapes}"
    for passage_id, content in first.items():
        assert client.get(f"/v1/passages/{passage_id}").content == content
    listed = client.get("/v1/passages", params={"limit": 100}).json()["items"]
    assert {a["id"]: answer_json(a) for a in listed} == first
    batch = client.post("/v1/passages/batch", json={"passages": [
        {"bridge_id": "paper-23m", "client_passage_id": f"replay-{i}", **body}
        for i, body in enumerate(BODIES)]})
    assert batch.status_code == 200 and batch.json()["replayed"] == len(BODIES)
    assert [answer_json(a) for a in batch.json()["passages"]] == list(first.values())


def test_a_stored_form_that_would_change_the_answer_is_refused() -> None:
    served, passed_at, created_at = answer(1)
    row, _, body = encode(served, passed_at, created_at, None)
    assert answer_json(decode(row, body)) == answer_json(served)
    reordered = dict(reversed(list(served.items())))  # same content, another key order
    with pytest.raises(CodecError):
        encode(reordered, passed_at, created_at, None)
    with pytest.raises(CodecError):  # a time that differs from the answer's text
        encode(served, created_at.replace(year=2000), created_at, None)


def test_the_packed_detail_keeps_signs_nulls_and_duplicates() -> None:
    served, passed_at, created_at = answer(2)
    response = served["responses"][0]
    response.update(std=-0.0, residual=None, z=None, scatter_cov=5e-324)
    response["interval_90"] = [response["interval_90"][0], response["characteristic_value"]]
    row, _, body = encode(served, passed_at, created_at, None)
    decoded = decode(row, body)
    assert answer_json(decoded) == answer_json(served)
    assert str(decoded["responses"][0]["std"]) == "-0.0"
