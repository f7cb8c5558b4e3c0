"""POST/GET /v1/passages: evaluation, limits, idempotency, batch, listing, CSV."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient
from scipy import stats

from app.main import create_app
from app.services.passages import encode_cursor
from app.settings import Settings
from tests.app.conftest import ADMIN
from tests.app.modelfactory import OUTPUTS

#: CoV the fixture model's card carries per output.
CARD_COV = {name: cov for name, _, _, cov in OUTPUTS}

BODY = {"bridge_id": "paper-23m", "speed_kmh": 300.0, "passed_at": "2026-12-13T08:00:00Z"}


def test_passage_answer_has_limits_utilisation_and_verdict(client: TestClient) -> None:
    resp = client.post("/v1/passages", json=BODY)
    assert resp.status_code == 201, resp.text
    body = resp.json()
    disp = next(r for r in body["responses"] if r["name"] == "max_midspan_displacement_m")
    assert abs(disp["limit"] - 23.1 / 1600) < 1e-12, "deflection limit is span/1600 = 14.4 mm"
    assert abs(disp["expected_utilisation"] - disp["value"] / disp["limit"]) < 1e-12
    assert abs(disp["utilisation"] - disp["characteristic_value"] / disp["limit"]) < 1e-12
    assert body["characteristic_quantile"] == 0.95
    assert len(body["responses"]) == 6
    worst = max(body["responses"], key=lambda r: r["utilisation"])
    assert body["governing_criterion"] == worst["name"]
    assert body["verdict"] == "pass" and body["in_domain"] is True and body["warnings"] == []
    assert body["inputs"] == {"elastic_modulus_pa": 3.45e10, "damping_ratio": 0.02,
                              "carbody_mass_kg": 44000.0, "speed_kmh": 300.0}
    assert body["model_id"] == "paper-23m/1" and body["model_version"] == "1"


def test_fail_verdict_when_limit_lowered(client: TestClient) -> None:
    patch = {"limits": {"deck_acceleration_m_s2": 0.5}}  # the lowest sane deck limit
    assert client.patch("/v1/bridges/paper-23m", json=patch, headers=ADMIN).status_code == 200
    body = client.post("/v1/passages", json=BODY).json()
    assert body["verdict"] == "fail"
    assert body["governing_criterion"] == "max_deck_acceleration_m_s2"
    assert body["max_utilisation"] > 1


def test_characteristic_value_is_the_normal_quantile_of_the_card_scatter(
    make_settings: Callable[..., Settings],
) -> None:
    with TestClient(create_app(make_settings(characteristic_quantile=0.99))) as c:
        body = c.post("/v1/passages", json=BODY).json()
    assert body["characteristic_quantile"] == 0.99
    k = stats.norm.ppf(0.99)
    for r in body["responses"]:
        cov = CARD_COV[r["name"]]
        assert r["scatter_cov"] == cov
        assert math.isclose(r["characteristic_value"], r["value"] * (1 + k * cov), rel_tol=1e-12)
        assert math.isclose(r["utilisation"], r["characteristic_value"] / r["limit"],
                            rel_tol=1e-12)
    worst = max(body["responses"], key=lambda r: r["utilisation"])
    assert body["governing_criterion"] == worst["name"]
    assert body["max_utilisation"] == worst["utilisation"]


def test_verdict_fails_when_only_the_characteristic_value_exceeds(client: TestClient) -> None:
    first = client.post("/v1/passages", json=BODY).json()
    qp = next(r for r in first["responses"] if r["name"] == "max_derailment_coefficient")
    k = stats.norm.ppf(0.95)
    limit = qp["value"] * (1 + 0.5 * k * CARD_COV["max_derailment_coefficient"])
    patch = {"limits": {"derailment_coefficient": limit}}
    assert client.patch("/v1/bridges/paper-23m", json=patch, headers=ADMIN).status_code == 200
    body = client.post("/v1/passages", json=BODY).json()
    again = next(r for r in body["responses"] if r["name"] == "max_derailment_coefficient")
    assert again["value"] < limit < again["characteristic_value"]
    assert max(r["expected_utilisation"] for r in body["responses"]) < 0.8, (
        "the expected values alone would pass"
    )
    assert body["verdict"] == "fail"
    assert body["governing_criterion"] == "max_derailment_coefficient"
    assert body["max_utilisation"] == again["utilisation"] > 1


def test_card_without_scatter_gives_characteristic_equal_to_value(
    plain_client: TestClient,
) -> None:
    body = plain_client.post("/v1/passages", json=BODY).json()
    assert body["characteristic_quantile"] == 0.95
    for r in body["responses"]:
        assert r["scatter_cov"] is None
        assert r["characteristic_value"] == r["value"]
        assert r["utilisation"] == r["expected_utilisation"]


def test_out_of_domain_warns_and_strict_refuses(client: TestClient) -> None:
    fast = {**BODY, "speed_kmh": 450.0}
    body = client.post("/v1/passages", json=fast).json()
    assert body["in_domain"] is False
    assert body["warnings"] == [
        "speed_kmh=450 outside the model's training range [200, 380] km/h"
    ]
    resp = client.post("/v1/passages", json={**fast, "strict": True})
    assert resp.status_code == 422
    assert resp.json() == {"error": "out_of_domain",
                           "detail": "speed_kmh=450 outside the model's training range "
                                     "[200, 380] km/h"}


def test_validation_error_names_field_and_range(client: TestClient) -> None:
    resp = client.post("/v1/passages", json={**BODY, "speed_kmh": -5})
    assert resp.status_code == 422
    body = resp.json()
    assert body["error"] == "validation_error"
    assert body["detail"] == "speed_kmh: Input should be greater than 0"
    assert body["fields"][0]["field"] == "speed_kmh"
    resp = client.post("/v1/passages", json={**BODY, "damping_ratio": 0.9})
    assert resp.json()["detail"] == "damping_ratio: Input should be less than 0.5"


def test_unknown_bridge_is_404(client: TestClient) -> None:
    resp = client.post("/v1/passages", json={**BODY, "bridge_id": "nowhere"})
    assert resp.status_code == 404
    assert resp.json() == {"error": "not_found", "detail": "bridge 'nowhere' not found"}


def test_idempotent_retry_and_conflict(client: TestClient) -> None:
    keyed = {**BODY, "client_passage_id": "G1-0800"}
    first = client.post("/v1/passages", json=keyed)
    again = client.post("/v1/passages", json=keyed)
    assert (first.status_code, again.status_code) == (201, 200)
    assert again.json() == first.json()
    other = client.post("/v1/passages", json={**keyed, "speed_kmh": 310.0})
    assert other.status_code == 409
    assert other.json()["detail"] == (
        "client_passage_id 'G1-0800' was stored with a different body"
    )
    assert len(client.get("/v1/passages").json()["items"]) == 1


def test_batch_is_stored_and_capped(client: TestClient) -> None:
    items = [{**BODY, "speed_kmh": 250.0 + i} for i in range(20)]
    resp = client.post("/v1/passages/batch", json={"passages": items})
    assert resp.status_code == 201, resp.text
    body = resp.json()
    assert (body["created"], body["replayed"]) == (20, 0)
    assert [p["inputs"]["speed_kmh"] for p in body["passages"]] == [250.0 + i for i in range(20)]
    too_many = {"passages": [BODY] * 1001}
    resp = client.post("/v1/passages/batch", json=too_many)
    assert resp.status_code == 422
    assert resp.json()["detail"] == "passages: List should have at most 1000 items after " \
                                    "validation, not 1001"


def test_batch_duplicate_key_is_refused(client: TestClient) -> None:
    dup = {**BODY, "client_passage_id": "same"}
    resp = client.post("/v1/passages/batch", json={"passages": [dup, dup]})
    assert resp.status_code == 422
    assert resp.json()["detail"] == "passages: client_passage_id repeated inside the batch"


def test_list_filters_and_cursor_pagination(client: TestClient) -> None:
    for hour in range(5):
        client.post("/v1/passages", json={**BODY, "passed_at": f"2026-12-13T0{hour}:00:00Z"})
    client.patch("/v1/bridges/paper-23m", json={"limits": {"deck_acceleration_m_s2": 0.5}},
                 headers=ADMIN)
    client.post("/v1/passages", json={**BODY, "passed_at": "2026-12-13T09:00:00Z"})
    page1 = client.get("/v1/passages", params={"limit": 2}).json()
    page2 = client.get("/v1/passages", params={"limit": 2, "cursor": page1["next_cursor"]}).json()
    seen = [p["passed_at"] for p in page1["items"] + page2["items"]]
    assert seen == [f"2026-12-13T0{h}:00:00Z" for h in range(4)]
    window = client.get("/v1/passages", params={"since": "2026-12-13T01:00:00Z",
                                                "until": "2026-12-13T03:00:00+00:00"}).json()
    assert [p["passed_at"][11:13] for p in window["items"]] == ["01", "02"]
    failed = client.get("/v1/passages", params={"verdict": "fail"}).json()
    assert [p["passed_at"][11:13] for p in failed["items"]] == ["09"]
    assert failed["next_cursor"] is None
    bad = client.get("/v1/passages", params={"cursor": "garbage!"})
    assert bad.status_code == 422
    assert bad.json()["detail"] == "cursor: not a cursor issued by this service"


def test_csv_export(client: TestClient) -> None:
    for speed in (280.0, 300.0, 320.0):
        client.post("/v1/passages", json={**BODY, "speed_kmh": speed})
    resp = client.get("/v1/passages", params={"format": "csv"})
    assert resp.status_code == 200 and resp.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(resp.text)))
    assert [float(r["speed_kmh"]) for r in rows] == [280.0, 300.0, 320.0]
    assert all(float(r["max_midspan_displacement_m"]) > 0 for r in rows)
    answers = client.get("/v1/passages").json()["items"]
    for row, answer in zip(rows, answers, strict=True):
        by_name = {r["name"]: r for r in answer["responses"]}
        unloading = by_name["max_wheel_unloading_rate"]
        assert float(row["max_wheel_unloading_rate_characteristic"]) == pytest.approx(
            unloading["characteristic_value"], rel=1e-12), "characteristic value exported"
        assert float(row["characteristic_quantile"]) == answer["characteristic_quantile"]
    via_accept = client.get("/v1/passages", headers={"Accept": "text/csv"})
    assert via_accept.text == resp.text


#: passed_at / since / until are refused outside this UTC window (converting the edges of
#: Python's datetime range to UTC overflowed into a 500).
UTC_RANGE = "Input should lie between 1970-01-01T00:00:00Z and 9999-12-30T23:59:59Z " \
            "after conversion to UTC"


@pytest.mark.parametrize("passed_at", ["9999-12-31T23:59:59-23:59", "0001-01-01T00:00:00+01:00",
                                       "1969-12-31T23:59:59Z", "9999-12-31T00:00:00Z"])
def test_passed_at_outside_the_utc_range_is_422(client: TestClient, passed_at: str) -> None:
    resp = client.post("/v1/passages", json={**BODY, "passed_at": passed_at})
    assert resp.status_code == 422, resp.text
    assert resp.json()["detail"] == f"passed_at: {UTC_RANGE}"
    batch = client.post("/v1/passages/batch", json={"passages": [{**BODY, "passed_at": passed_at}]})
    assert batch.status_code == 422
    assert batch.json()["detail"] == f"passages.0.passed_at: {UTC_RANGE}"


def test_passed_at_at_the_edges_of_the_utc_range_is_stored(client: TestClient) -> None:
    for passed_at, stored in [("1970-01-01T01:00:00+01:00", "1970-01-01T00:00:00Z"),
                              ("9999-12-30T23:59:59Z", "9999-12-30T23:59:59Z")]:
        resp = client.post("/v1/passages", json={**BODY, "passed_at": passed_at})
        assert resp.status_code == 201, resp.text
        assert resp.json()["passed_at"] == stored
    assert len(client.get("/v1/passages").json()["items"]) == 2


@pytest.mark.parametrize(("name", "value"), [("since", "9999-12-31T23:59:59-23:59"),
                                             ("until", "0001-01-01T00:00:00+23:59")])
def test_since_until_outside_the_utc_range_is_422(
    client: TestClient, name: str, value: str
) -> None:
    for fmt in ("json", "csv"):
        resp = client.get("/v1/passages", params={name: value, "format": fmt})
        assert resp.status_code == 422, resp.text
        assert resp.json()["detail"] == f"query.{name}: {UTC_RANGE}"


@pytest.mark.parametrize("cursor", [
    "czk5OTk5OTk5OTk5OTk5OTk5OTk5",  # "s99999999999999999999": more than SQLite's int64
    "cy0x",  # "s-1"
    "cyAx",  # "s 1"
    "czFfMA",  # "s1_0"
])
def test_cursor_out_of_range_is_422_before_streaming(client: TestClient, cursor: str) -> None:
    client.post("/v1/passages", json=BODY)
    for fmt in ("json", "csv"):
        resp = client.get("/v1/passages", params={"cursor": cursor, "format": fmt})
        assert resp.status_code == 422, resp.text
        assert resp.json()["detail"] == "cursor: not a cursor issued by this service"


def test_largest_valid_cursor_gives_an_empty_page(client: TestClient) -> None:
    client.post("/v1/passages", json=BODY)
    resp = client.get("/v1/passages", params={"cursor": encode_cursor(2**63 - 1)})
    assert resp.status_code == 200 and resp.json() == {"items": [], "next_cursor": None}


def test_denormal_limit_is_refused_and_listing_keeps_working(client: TestClient) -> None:
    resp = client.patch("/v1/bridges/paper-23m",
                        json={"limits": {"deflection_ratio": 1e-320}}, headers=ADMIN)
    assert resp.status_code == 422
    assert resp.json()["detail"] == "limits.deflection_ratio: Input should be in [0.0001, 0.01]"
    assert client.post("/v1/passages", json=BODY).status_code == 201
    listing = client.get("/v1/passages")
    assert listing.status_code == 200 and len(listing.json()["items"]) == 1
