"""POST/GET /v1/passages: evaluation, limits, idempotency, batch, listing, CSV."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scipy import stats

from app.main import create_app
from app.services.passages import encode_cursor
from app.settings import Settings
from app.surrogate import Surrogate
from tests.app.conftest import ADMIN
from tests.app.problems import error_of

BODY = {"bridge_id": "paper-23m", "speed_kmh": 300.0, "passed_at": "2026-12-13T08:00:00Z"}
#: The paper point of BODY as the surrogate sees it (E, damping from the bridge, mid mass).
PAPER_X = [3.45e10, 0.02, 44000.0, 300.0]
Z95 = stats.norm.ppf(0.95)


def _by_name(body: dict) -> dict[str, dict]:
    return {r["name"]: r for r in body["responses"]}


def test_passage_answer_has_limits_utilisation_and_verdict(client: TestClient) -> None:
    resp = client.post("/v1/passages", json=BODY)
    assert resp.status_code == 201, resp.text
    body = resp.json()
    disp = _by_name(body)["max_midspan_displacement_m"]
    assert abs(disp["limit"] - 23.1 / 1600) < 1e-12, "deflection limit is span/1600 = 14.4 mm"
    assert disp["limit_basis"] == "TB 10621 / paper: L/1600"
    assert abs(disp["expected_utilisation"] - disp["value"] / disp["limit"]) < 1e-12
    assert abs(disp["utilisation"] - disp["characteristic_value"] / disp["limit"]) < 1e-12
    assert body["characteristic_quantile"] == 0.95
    assert len(body["responses"]) == 6
    worst = max(body["responses"], key=lambda r: r["utilisation"])
    assert body["governing_criterion"] == worst["name"]
    assert body["verdict"] == "pass" and body["in_domain"] is True and body["warnings"] == []
    assert body["verdict_reason"].startswith(f"{worst['name']}: characteristic value ")
    assert body["verdict_reason"].endswith("(< 0.8)")
    assert body["inputs"] == {"elastic_modulus_pa": 3.45e10, "damping_ratio": 0.02,
                              "carbody_mass_kg": 44000.0, "speed_kmh": 300.0}
    assert body["model_id"] == "paper-23m/1" and body["model_version"] == "1"


def test_response_fields_are_the_lognormal_of_the_graph(client: TestClient, models_dir) -> None:
    """value, std, interval_90, characteristic_value and scatter_cov from mu, sigma_a, sigma."""
    body = client.post("/v1/passages", json=BODY).json()
    model = Surrogate(models_dir / "paper-23m" / "1")
    pred = model.predict(np.array([PAPER_X]))
    for k, spec in enumerate(model.card.outputs):
        r = _by_name(body)[spec.name]
        mu, sigma_a, sigma = (pred.log_location[0, k], pred.log_scale_passage[0, k],
                              pred.log_scale[0, k])
        assert r["unit"] == spec.unit
        assert r["value"] == pytest.approx(pred.expected[0, k], rel=1e-12)
        lognormal = stats.lognorm(s=sigma, scale=np.exp(mu))
        assert r["std"] == pytest.approx(lognormal.std(), rel=1e-9), spec.name
        assert r["interval_90"] == pytest.approx([lognormal.ppf(0.05), lognormal.ppf(0.95)],
                                                 rel=1e-9), spec.name
        assert r["characteristic_value"] == pytest.approx(lognormal.ppf(0.95), rel=1e-9)
        assert r["scatter_cov"] == pytest.approx(np.sqrt(np.expm1(sigma_a**2)), rel=1e-9)
        assert r["skill"] == spec.metrics.skill
        assert r["surrogate_log_std"] == spec.surrogate_log_std


def test_response_relations(make_settings: Callable[..., Settings]) -> None:
    """The interval holds the median; the characteristic value lies between median and 95 %."""
    with TestClient(create_app(make_settings(characteristic_quantile=0.9))) as c:
        body = c.post("/v1/passages", json=BODY).json()
    assert body["characteristic_quantile"] == 0.9
    for r in body["responses"]:
        low, high = r["interval_90"]
        median = math.sqrt(low * high)  # symmetric in log space
        sigma = math.log(high / low) / (2 * Z95)
        assert low < median < high, r["name"]
        assert median < r["characteristic_value"] < high, r["name"]
        assert r["characteristic_value"] == pytest.approx(
            median * math.exp(stats.norm.ppf(0.9) * sigma), rel=1e-9)
        assert math.isclose(r["utilisation"], r["characteristic_value"] / r["limit"],
                            rel_tol=1e-12)
        assert math.isfinite(r["utilisation"]) and math.isfinite(r["expected_utilisation"])
        assert r["scatter_cov"] <= math.sqrt(math.expm1(sigma**2)) * (1 + 1e-12), (
            "sigma_a <= sigma"
        )
    worst = max(body["responses"], key=lambda r: r["utilisation"])
    assert body["governing_criterion"] == worst["name"]
    assert body["max_utilisation"] == worst["utilisation"]


def test_fail_verdict_when_limit_lowered(client: TestClient) -> None:
    patch = {"limits": {"deck_acceleration_m_s2": 0.5}}  # the lowest sane deck limit
    assert client.patch("/v1/bridges/paper-23m", json=patch, headers=ADMIN).status_code == 200
    body = client.post("/v1/passages", json=BODY).json()
    assert body["verdict"] == "fail"
    assert body["governing_criterion"] == "max_deck_acceleration_m_s2"
    assert body["max_utilisation"] > 1
    assert body["verdict_reason"].endswith("(>= 1)")


def test_limits_and_bases_come_from_the_bridge(client: TestClient) -> None:
    patch = {"limits": {"wheel_unloading_rate": 0.55, "deck_acceleration_m_s2": 3.5},
             "limit_basis": {"wheel_unloading_rate": "operator rule R-12: dP/P <= 0.55"}}
    resp = client.patch("/v1/bridges/paper-23m", json=patch, headers=ADMIN)
    assert resp.status_code == 200, resp.text
    by_name = _by_name(client.post("/v1/passages", json=BODY).json())
    wheel, deck = by_name["max_wheel_unloading_rate"], by_name["max_deck_acceleration_m_s2"]
    assert wheel["limit"] == 0.55 and wheel["limit_basis"] == "operator rule R-12: dP/P <= 0.55"
    assert deck["limit"] == 3.5
    assert deck["limit_basis"] == "EN 1990 A2 A2.4.4.2.1: 3.5 m/s² ballasted deck"
    assert wheel["utilisation"] == pytest.approx(wheel["characteristic_value"] / 0.55, rel=1e-12)


def test_verdict_fails_when_only_the_characteristic_value_exceeds(client: TestClient) -> None:
    first = _by_name(client.post("/v1/passages", json=BODY).json())
    qp = first["max_derailment_coefficient"]
    limit = 0.5 * (qp["value"] + qp["characteristic_value"])
    patch = {"limits": {"derailment_coefficient": limit}}
    assert client.patch("/v1/bridges/paper-23m", json=patch, headers=ADMIN).status_code == 200
    body = client.post("/v1/passages", json=BODY).json()
    again = _by_name(body)["max_derailment_coefficient"]
    assert again["value"] < limit < again["characteristic_value"]
    assert max(r["expected_utilisation"] for r in body["responses"]) < 0.8, (
        "the expected values alone would pass"
    )
    assert body["verdict"] == "fail"
    assert body["governing_criterion"] == "max_derailment_coefficient"
    assert body["max_utilisation"] == again["utilisation"] > 1


@pytest.mark.parametrize(("field", "value", "warning"), [
    ("speed_kmh", 450.0, "speed_kmh=450 outside the model's training range [200, 380] km/h"),
    ("elastic_modulus_pa", 2.0e10,
     "elastic_modulus_pa=2e+10 outside the model's training range [2.7e+10, 4.2e+10] Pa"),
    ("damping_ratio", 0.005,
     "damping_ratio=0.005 outside the model's training range [0.01, 0.035] 1"),
])
def test_out_of_domain_is_unknown_and_strict_refuses(
    client: TestClient, field: str, value: float, warning: str
) -> None:
    outside = {**BODY, field: value}
    resp = client.post("/v1/passages", json=outside)
    assert resp.status_code == 201, resp.text
    body = resp.json()
    assert body["in_domain"] is False
    assert body["verdict"] == "unknown", "never pass outside the validated domain"
    assert body["warnings"] == [warning]
    assert body["verdict_reason"] == (
        f"inputs outside the model's validated domain ({warning}): the prediction is an "
        "extrapolation, so no verdict"
    )
    assert all(math.isfinite(r["utilisation"]) for r in body["responses"])
    resp = client.post("/v1/passages", json={**outside, "strict": True})
    assert resp.status_code == 422
    assert error_of(resp) == ("out_of_domain", warning)


def test_unknown_verdict_is_listed_filtered_and_exported(client: TestClient) -> None:
    client.post("/v1/passages", json=BODY)
    client.post("/v1/passages", json={**BODY, "speed_kmh": 450.0})
    unknown = client.get("/v1/passages", params={"verdict": "unknown"})
    assert unknown.status_code == 200, unknown.text
    assert [p["inputs"]["speed_kmh"] for p in unknown.json()["items"]] == [450.0]
    rows = list(csv.DictReader(io.StringIO(
        client.get("/v1/passages", params={"format": "csv"}).text)))
    assert [r["verdict"] for r in rows] == ["pass", "unknown"]
    assert rows[1]["verdict_reason"].startswith("inputs outside the model's validated domain")


@pytest.mark.parametrize(("field", "value", "message"), [
    ("speed_kmh", -5, "speed_kmh: Input should be in (0, 600]"),
    ("speed_kmh", 0, "speed_kmh: Input should be in (0, 600]"),
    ("speed_kmh", 601, "speed_kmh: Input should be in (0, 600]"),
    ("carbody_mass_kg", 0, "carbody_mass_kg: Input should be in (0, 200000]"),
    ("carbody_mass_kg", 250_000, "carbody_mass_kg: Input should be in (0, 200000]"),
    ("elastic_modulus_pa", 1e9, "elastic_modulus_pa: Input should be in (1e+09, 1e+12]"),
    ("elastic_modulus_pa", 2e12, "elastic_modulus_pa: Input should be in (1e+09, 1e+12]"),
    ("damping_ratio", 0, "damping_ratio: Input should be in (0, 0.5)"),
    ("damping_ratio", 0.5, "damping_ratio: Input should be in (0, 0.5)"),
    ("speed_kmh", True, "speed_kmh: Input should be a valid number"),
    ("speed_kmh", "300", "speed_kmh: Input should be a valid number"),
    ("damping_ratio", "0.02", "damping_ratio: Input should be a valid number"),
    ("strict", "yes", "strict: Input should be a valid boolean"),
    ("strict", 1, "strict: Input should be a valid boolean"),
])
def test_impossible_or_mistyped_inputs_are_422(
    client: TestClient, field: str, value: object, message: str
) -> None:
    resp = client.post("/v1/passages", json={**BODY, field: value})
    assert resp.status_code == 422, resp.text
    body = resp.json()
    assert body["error"] == "validation_error"
    assert body["detail"] == message
    assert body["fields"][0]["field"] == field


def test_integers_are_accepted_for_numbers(client: TestClient) -> None:
    resp = client.post("/v1/passages", json={**BODY, "speed_kmh": 300, "carbody_mass_kg": 44000,
                                             "elastic_modulus_pa": 34500000000})
    assert resp.status_code == 201, resp.text
    assert resp.json()["inputs"] == {"elastic_modulus_pa": 3.45e10, "damping_ratio": 0.02,
                                     "carbody_mass_kg": 44000.0, "speed_kmh": 300.0}


def test_unknown_bridge_is_404(client: TestClient) -> None:
    resp = client.post("/v1/passages", json={**BODY, "bridge_id": "nowhere"})
    assert resp.status_code == 404
    assert error_of(resp) == ("not_found", "bridge 'nowhere' not found")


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
    assert bad.json()["detail"] == "query.cursor: not a cursor issued by this service"
    assert [f["field"] for f in bad.json()["fields"]] == ["query.cursor"]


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
        assert resp.json()["detail"] == "query.cursor: not a cursor issued by this service"
        assert [f["field"] for f in resp.json()["fields"]] == ["query.cursor"]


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
