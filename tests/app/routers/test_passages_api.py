"""Passages API conventions: Location of a created passage, GET /v1/passages/{id},
order=asc|desc with cursor pages (JSON and CSV), cursors refused as a named field."""

from __future__ import annotations

import csv
import io

import pytest
from fastapi.testclient import TestClient

from app.schemas.passages import encode_cursor

BODY = {"bridge_id": "paper-23m", "speed_kmh": 300.0}


def _post_hours(client: TestClient, hours: range) -> list[str]:
    ids = []
    for hour in hours:
        resp = client.post("/v1/passages", json={**BODY, "passed_at": f"2026-12-13T{hour:02}:00Z"})
        assert resp.status_code == 201, resp.text
        ids.append(resp.json()["id"])
    return ids


def test_created_passage_has_location_and_is_readable_there(client: TestClient) -> None:
    resp = client.post("/v1/passages", json={**BODY, "client_passage_id": "G1-0800"})
    assert resp.status_code == 201
    assert resp.headers["location"] == f"/v1/passages/{resp.json()['id']}"
    stored = client.get(resp.headers["location"])
    assert stored.status_code == 200
    assert stored.json() == resp.json()
    replay = client.post("/v1/passages", json={**BODY, "client_passage_id": "G1-0800"})
    assert replay.status_code == 200 and "location" not in replay.headers


def test_batch_has_no_location_but_every_item_is_readable(client: TestClient) -> None:
    resp = client.post("/v1/passages/batch", json={"passages": [BODY, BODY]})
    assert resp.status_code == 201 and "location" not in resp.headers
    for item in resp.json()["passages"]:
        assert client.get(f"/v1/passages/{item['id']}").json() == item


@pytest.mark.parametrize(("passage_id", "status"), [("0" * 32, 404), ("not-an-id", 422)])
def test_unknown_or_malformed_passage_id(
    client: TestClient, passage_id: str, status: int
) -> None:
    resp = client.get(f"/v1/passages/{passage_id}")
    assert resp.status_code == status
    assert resp.headers["content-type"].startswith("application/problem+json")
    if status == 404:
        assert resp.json()["detail"] == (f"passage {passage_id!r} not found "
                                         "(never stored, or archived)")


@pytest.mark.parametrize("order", ["asc", "desc"])
def test_cursor_pages_in_both_orders(client: TestClient, order: str) -> None:
    ids = _post_hours(client, range(5))
    expected = ids if order == "asc" else ids[::-1]
    seen: list[str] = []
    cursor = None
    while True:
        params: dict[str, str | int] = {"limit": 2, "order": order}
        if cursor is not None:
            params["cursor"] = cursor
        page = client.get("/v1/passages", params=params).json()
        seen += [p["id"] for p in page["items"]]
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert seen == expected
    csv_text = client.get("/v1/passages", params={"format": "csv", "order": order}).text
    assert [r["id"] for r in csv.DictReader(io.StringIO(csv_text))] == expected
    first = client.get("/v1/passages", params={"limit": 2, "order": order}).json()
    rest = client.get("/v1/passages", params={"format": "csv", "order": order,
                                              "cursor": first["next_cursor"]}).text
    assert [r["id"] for r in csv.DictReader(io.StringIO(rest))] == expected[2:]


def test_default_order_is_oldest_first_and_bad_order_is_422(client: TestClient) -> None:
    ids = _post_hours(client, range(3))
    assert [p["id"] for p in client.get("/v1/passages").json()["items"]] == ids
    resp = client.get("/v1/passages", params={"order": "newest"})
    assert resp.status_code == 422
    assert [f["field"] for f in resp.json()["fields"]] == ["query.order"]


def test_desc_cursor_at_the_largest_seq_lists_everything(client: TestClient) -> None:
    ids = _post_hours(client, range(3))
    page = client.get("/v1/passages", params={"order": "desc",
                                              "cursor": encode_cursor(2**63 - 1)}).json()
    assert [p["id"] for p in page["items"]] == ids[::-1]


@pytest.mark.parametrize("fmt", ["json", "csv"])
def test_cursor_beyond_int64_names_the_field_before_any_stream(
    client: TestClient, fmt: str
) -> None:
    client.post("/v1/passages", json=BODY)
    resp = client.get("/v1/passages", params={"cursor": "czk5OTk5OTk5OTk5OTk5OTk5OTk5",
                                              "format": fmt})
    assert resp.status_code == 422, resp.text
    assert resp.json()["fields"] == [{"field": "query.cursor", "message":
                                      "query.cursor: not a cursor issued by this service"}]


def test_since_after_until_names_the_field(client: TestClient) -> None:
    resp = client.get("/v1/passages", params={"since": "2026-12-14T00:00:00Z",
                                              "until": "2026-12-13T00:00:00Z"})
    assert resp.status_code == 422
    assert [f["field"] for f in resp.json()["fields"]] == ["query.since"]


def test_openapi_documents_location_on_201(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    for path in ("/v1/passages", "/v1/bridges"):
        assert "Location" in paths[path]["post"]["responses"]["201"]["headers"], path
