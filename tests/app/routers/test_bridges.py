"""Bridges: default bridge, create and update (admin), the standard deviations of the inspected
E and damping, section properties, limits and bases."""

from __future__ import annotations

import json
from datetime import UTC, datetime

import pytest
from fastapi.testclient import TestClient

from app.limits import LIMIT_BOUNDS, limit_basis_for
from app.schemas.bridges import BridgeOut
from app.services.bridges import simcore_bridge_config
from tests.app.conftest import ADMIN
from tests.app.problems import error_of

NEW = {"id": "girder-24m", "name": "24 m", "span_m": 24.0, "elastic_modulus_pa": 3.4e10,
       "damping_ratio": 0.02}
SECTION = {"poisson_ratio": 0.2, "area_m2": 8.494, "inertia_vertical_m4": 6.78,
           "inertia_lateral_m4": 80.296, "torsion_constant_m4": 11.5, "density_kg_m3": 2500.0,
           "extra_mass_kg_m": 16000.0, "track_eccentricity_m": 2.5, "deck_width_m": 13.1,
           "rail_height_above_shear_centre_m": 1.3}
CODE_BASIS = {
    "deflection_ratio": "TB 10621 / paper: L/1600",
    "deck_acceleration_m_s2": "EN 1990 A2 A2.4.4.2.1: 5 m/s² ballastless deck",
    "derailment_coefficient": "Q/P <= 0.8 (TB 10621 / UIC 518)",
    "wheel_unloading_rate": "dP/P <= 0.6 (TB 10621)",
    "carbody_vertical_acceleration_m_s2":
        "1.3 m/s² vertical (EN 1990 A2 A2.4.4.3 comfort / TB 10621)",
    "carbody_lateral_acceleration_m_s2":
        "1.0 m/s² lateral (EN 1990 A2 A2.4.4.3 comfort / TB 10621)",
}


def _today() -> str:
    return datetime.now(UTC).date().isoformat()


def test_default_bridge(client: TestClient) -> None:
    bridge = client.get("/v1/bridges/paper-23m").json()
    assert bridge["span_m"] == 23.1 and bridge["elastic_modulus_pa"] == 3.45e10
    assert bridge["damping_ratio"] == 0.02 and bridge["active_model_version"] == "1"
    assert abs(bridge["deflection_limit_m"] - 0.0144375) < 1e-12
    assert bridge["limits"] == {
        "deflection_ratio": 0.000625, "deck_acceleration_m_s2": 5.0,
        "derailment_coefficient": 0.8, "wheel_unloading_rate": 0.6,
        "carbody_vertical_acceleration_m_s2": 1.3, "carbody_lateral_acceleration_m_s2": 1.0,
    }
    assert {k: bridge[k] for k in SECTION} == SECTION, "the paper's section (simcore defaults)"
    assert bridge["limit_basis"] == CODE_BASIS
    # paper Table 3 coefficients of variation: 0.08 * 3.45e10 = 2.76e9, 0.15 * 0.02 = 0.003
    assert (bridge["elastic_modulus_std_pa"], bridge["damping_ratio_std"]) == (2.76e9, 0.003)


def test_create_and_conflict(client: TestClient) -> None:
    new = NEW
    assert client.post("/v1/bridges", json=new).status_code == 401
    resp = client.post("/v1/bridges", json=new, headers=ADMIN)
    assert resp.status_code == 201 and resp.json()["active_model_version"] is None
    assert {k: resp.json()[k] for k in SECTION} == SECTION
    again = client.post("/v1/bridges", json=new, headers=ADMIN)
    assert again.status_code == 409
    assert error_of(again) == ("conflict", "bridge 'girder-24m' already exists")
    ids = [b["id"] for b in client.get("/v1/bridges").json()]
    assert ids == ["girder-24m", "paper-23m"]
    resp = client.post("/v1/passages", json={"bridge_id": "girder-24m", "speed_kmh": 300})
    assert resp.status_code == 409
    assert error_of(resp) == ("no_active_model", "bridge 'girder-24m' has no active model loaded")


def test_create_with_the_full_section_and_simcore_config(client: TestClient) -> None:
    section = {"poisson_ratio": 0.18, "area_m2": 9.1, "inertia_vertical_m4": 7.4,
               "inertia_lateral_m4": 85.0, "torsion_constant_m4": 12.2, "density_kg_m3": 2550,
               "extra_mass_kg_m": 15000, "track_eccentricity_m": -2.4, "deck_width_m": 12.6,
               "rail_height_above_shear_centre_m": 1.1}
    resp = client.post("/v1/bridges", json={**NEW, **section}, headers=ADMIN)
    assert resp.status_code == 201, resp.text
    assert {k: resp.json()[k] for k in section} == section
    config = simcore_bridge_config(BridgeOut.model_validate(resp.json()))
    assert config == {"span_m": 24.0, "elastic_modulus_pa": 3.4e10, "damping_ratio": 0.02,
                      **{k: float(v) for k, v in section.items()}}
    stored = client.get("/v1/bridges/girder-24m").json()
    assert {k: stored[k] for k in section} == section


def test_patch_section_properties(client: TestClient) -> None:
    resp = client.patch("/v1/bridges/paper-23m",
                        json={"inertia_vertical_m4": 6.5, "extra_mass_kg_m": 17000},
                        headers=ADMIN)
    assert resp.status_code == 200, resp.text
    body = resp.json()
    assert (body["inertia_vertical_m4"], body["extra_mass_kg_m"]) == (6.5, 17000.0)
    assert body["area_m2"] == 8.494, "omitted properties keep their value"
    assert client.get("/v1/bridges/paper-23m").json()["inertia_vertical_m4"] == 6.5


@pytest.mark.parametrize(("field", "value", "message"), [
    ("area_m2", 0, "Input should be in (0, 100]"),
    ("area_m2", 101, "Input should be in (0, 100]"),
    ("poisson_ratio", 0.5, "Input should be in [0, 0.5)"),
    ("inertia_vertical_m4", 2e4, "Input should be in (0, 10000]"),
    ("inertia_lateral_m4", -1, "Input should be in (0, 10000]"),
    ("torsion_constant_m4", 0, "Input should be in (0, 10000]"),
    ("density_kg_m3", 1e6, "Input should be in (0, 100000]"),
    ("extra_mass_kg_m", -1, "Input should be in [0, 1e+06]"),
    ("track_eccentricity_m", 21, "Input should be in [-20, 20]"),
    ("deck_width_m", 0, "Input should be in (0, 100]"),
    ("rail_height_above_shear_centre_m", 25, "Input should be in [0, 20]"),
    ("span_m", 250, "Input should be in (0, 200]"),
    ("elastic_modulus_pa", 1e9, "Input should be in (1e+09, 1e+12]"),
    ("damping_ratio", 0.2, "Input should be in [0, 0.2)"),
    ("elastic_modulus_std_pa", 0, "Input should be in (0, 1e+11]"),
    ("elastic_modulus_std_pa", -1e9, "Input should be in (0, 1e+11]"),
    ("elastic_modulus_std_pa", 1.5e11, "Input should be in (0, 1e+11]"),
    ("damping_ratio_std", 0, "Input should be in (0, 0.05]"),
    ("damping_ratio_std", 0.06, "Input should be in (0, 0.05]"),
])
def test_section_out_of_range_is_422_naming_field_and_range(
    client: TestClient, field: str, value: float, message: str
) -> None:
    resp = client.post("/v1/bridges", json={**NEW, field: value}, headers=ADMIN)
    assert resp.status_code == 422
    assert resp.json()["detail"] == f"{field}: {message}"
    assert resp.json()["fields"][0]["field"] == field
    if field != "span_m":
        resp = client.patch("/v1/bridges/paper-23m", json={field: value}, headers=ADMIN)
        assert resp.status_code == 422
        assert resp.json()["detail"] == f"{field}: {message}"


@pytest.mark.parametrize("value", ["8.5", True, None, [8.5]])
def test_numbers_are_strict(client: TestClient, value: object) -> None:
    resp = client.post("/v1/bridges", json={**NEW, "area_m2": value}, headers=ADMIN)
    assert resp.status_code == 422, resp.text
    assert resp.json()["fields"][0]["field"] == "area_m2"
    if value is not None:
        patch = client.patch("/v1/bridges/paper-23m", json={"limits": {"wheel_unloading_rate":
                                                                       value}}, headers=ADMIN)
        assert patch.status_code == 422
        assert patch.json()["fields"][0]["field"] == "limits.wheel_unloading_rate"


def test_integers_are_numbers(client: TestClient) -> None:
    resp = client.post("/v1/bridges", json={**NEW, "span_m": 24, "density_kg_m3": 2500,
                                            "limits": {"deck_acceleration_m_s2": 5}},
                       headers=ADMIN)
    assert resp.status_code == 201, resp.text
    assert resp.json()["span_m"] == 24.0


@pytest.mark.parametrize("raw", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_refused(client: TestClient, raw: str) -> None:
    body = json.dumps(NEW).replace('"damping_ratio": 0.02', f'"damping_ratio": {raw}')
    resp = client.post("/v1/bridges", content=body, headers={**ADMIN,
                                                             "content-type": "application/json"})
    assert resp.status_code == 422
    assert resp.json()["fields"][0]["field"] == "damping_ratio"
    patch = f'{{"limits": {{"deflection_ratio": {raw}}}}}'
    resp = client.patch("/v1/bridges/paper-23m", content=patch,
                        headers={**ADMIN, "content-type": "application/json"})
    assert resp.status_code == 422
    assert resp.json()["fields"][0]["field"] == "limits.deflection_ratio"


@pytest.mark.parametrize("name", sorted(LIMIT_BOUNDS))
def test_limits_outside_their_sane_range_are_422(client: TestClient, name: str) -> None:
    low, high = LIMIT_BOUNDS[name]
    message = f"limits.{name}: Input should be in [{low:g}, {high:g}]"
    for value in (low * 0.99, high * 1.01, 1e-320, 0, -1):
        resp = client.patch("/v1/bridges/paper-23m", json={"limits": {name: value}},
                            headers=ADMIN)
        assert resp.status_code == 422, (name, value)
        assert resp.json()["detail"] == message
        resp = client.post("/v1/bridges", json={**NEW, "limits": {name: value}}, headers=ADMIN)
        assert resp.status_code == 422
        assert resp.json()["detail"] == message
    for value in (low, high):
        resp = client.patch("/v1/bridges/paper-23m", json={"limits": {name: value}},
                            headers=ADMIN)
        assert resp.status_code == 200, resp.text


def test_limit_basis_follows_the_value(client: TestClient) -> None:
    def basis() -> dict[str, str]:
        return dict(client.get("/v1/bridges/paper-23m").json()["limit_basis"])

    resp = client.patch("/v1/bridges/paper-23m", json={"limits": {"deck_acceleration_m_s2": 3.5}},
                        headers=ADMIN)
    assert resp.json()["limit_basis"]["deck_acceleration_m_s2"] == (
        "EN 1990 A2 A2.4.4.2.1: 3.5 m/s² ballasted deck"), "another code value has its clause"
    client.patch("/v1/bridges/paper-23m", json={"limits": {"wheel_unloading_rate": 0.55}},
                 headers=ADMIN)
    assert basis()["wheel_unloading_rate"] == f"set by admin on {_today()}"
    text = "operator rule R-12: dP/P <= 0.55"
    client.patch("/v1/bridges/paper-23m", json={"limits": {"wheel_unloading_rate": 0.55},
                                                 "limit_basis": {"wheel_unloading_rate": text}},
                 headers=ADMIN)
    assert basis()["wheel_unloading_rate"] == text
    client.patch("/v1/bridges/paper-23m", json={"damping_ratio": 0.021}, headers=ADMIN)
    assert basis()["wheel_unloading_rate"] == text, "kept while the limit is unchanged"
    client.patch("/v1/bridges/paper-23m", json={"limits": {"wheel_unloading_rate": 0.6,
                                                            "deck_acceleration_m_s2": 5.0}},
                 headers=ADMIN)
    assert basis() == CODE_BASIS, "back at the code values: the code's basis again"
    bad = client.patch("/v1/bridges/paper-23m", json={"limit_basis": {"speed": "x"}},
                       headers=ADMIN)
    assert bad.status_code == 422 and bad.json()["fields"][0]["field"] == "limit_basis.speed"
    blank = client.patch("/v1/bridges/paper-23m",
                         json={"limit_basis": {"deflection_ratio": "  "}}, headers=ADMIN)
    assert blank.status_code == 422


def test_create_records_bases(client: TestClient) -> None:
    resp = client.post("/v1/bridges", json={
        **NEW, "limits": {"deflection_ratio": 1 / 2000, "derailment_coefficient": 0.7},
        "limit_basis": {"derailment_coefficient": "line rule: Q/P <= 0.7"}}, headers=ADMIN)
    assert resp.status_code == 201, resp.text
    assert resp.json()["limit_basis"] == {
        **CODE_BASIS, "deflection_ratio": f"set by admin on {_today()}",
        "derailment_coefficient": "line rule: Q/P <= 0.7"}


def test_limit_basis_for_every_output(client: TestClient) -> None:
    bridge = BridgeOut.model_validate(client.get("/v1/bridges/paper-23m").json())
    outputs = {
        "max_midspan_displacement_m": "deflection_ratio",
        "max_deck_acceleration_m_s2": "deck_acceleration_m_s2",
        "max_wheel_unloading_rate": "wheel_unloading_rate",
        "max_derailment_coefficient": "derailment_coefficient",
        "max_carbody_vertical_acceleration_m_s2": "carbody_vertical_acceleration_m_s2",
        "max_carbody_lateral_acceleration_m_s2": "carbody_lateral_acceleration_m_s2",
    }
    for output, limit in outputs.items():
        assert limit_basis_for(output, bridge) == CODE_BASIS[limit]
    assert limit_basis_for("max_midspan_lateral_displacement_m", bridge) is None


def test_inspection_update_feeds_passages(client: TestClient) -> None:
    resp = client.patch("/v1/bridges/paper-23m", json={"elastic_modulus_pa": 3.0e10},
                        headers=ADMIN)
    assert resp.status_code == 200 and resp.json()["elastic_modulus_pa"] == 3.0e10
    body = client.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300}).json()
    assert body["inputs"]["elastic_modulus_pa"] == 3.0e10
    resp = client.patch("/v1/bridges/paper-23m", json={"damping_ratio": 2}, headers=ADMIN)
    assert resp.status_code == 422
    assert resp.json()["detail"] == "damping_ratio: Input should be in [0, 0.2)"


def test_create_without_std_gets_the_paper_coefficients_of_variation(client: TestClient) -> None:
    new = {**NEW, "id": "girder-33", "elastic_modulus_pa": 3.3e10, "damping_ratio": 0.021}
    resp = client.post("/v1/bridges", json=new, headers=ADMIN)
    assert resp.status_code == 201, resp.text
    # 0.08 * 3.3e10 = 2.64e9 Pa; 0.15 * 0.021 = 0.00315
    expected = {"elastic_modulus_std_pa": 2.64e9, "damping_ratio_std": 0.00315}
    assert {k: resp.json()[k] for k in expected} == expected
    stored = client.get("/v1/bridges/girder-33").json()
    assert {k: stored[k] for k in expected} == expected
    nulls = {**new, "id": "girder-33b", "elastic_modulus_std_pa": None, "damping_ratio_std": None}
    resp = client.post("/v1/bridges", json=nulls, headers=ADMIN)
    assert resp.status_code == 201, resp.text
    assert {k: resp.json()[k] for k in expected} == expected, "null is omitted"
    config = simcore_bridge_config(BridgeOut.model_validate(stored))
    assert not set(expected) & set(config), "the stds are not simcore bridge properties"


def test_create_with_std_keeps_the_values_sent(client: TestClient) -> None:
    sent = {"elastic_modulus_std_pa": 1.5e9, "damping_ratio_std": 0.004}
    resp = client.post("/v1/bridges", json={**NEW, **sent}, headers=ADMIN)
    assert resp.status_code == 201, resp.text
    assert {k: resp.json()[k] for k in sent} == sent
    stored = client.get("/v1/bridges/girder-24m").json()
    assert {k: stored[k] for k in sent} == sent
    listed = {b["id"]: b for b in client.get("/v1/bridges").json()}["girder-24m"]
    assert {k: listed[k] for k in sent} == sent
    # upper ends: E 1e12 allows the whole range, 1e11 < 0.5 * 1e12 = 5e11
    top = {**NEW, "id": "stiff", "elastic_modulus_pa": 1e12, "elastic_modulus_std_pa": 1e11,
           "damping_ratio": 0.19, "damping_ratio_std": 0.05}
    resp = client.post("/v1/bridges", json=top, headers=ADMIN)
    assert resp.status_code == 201, resp.text
    assert (resp.json()["elastic_modulus_std_pa"], resp.json()["damping_ratio_std"]) == (
        1e11, 0.05)


@pytest.mark.parametrize(("field", "mean_name", "mean", "std", "message"), [
    # E 3.4e10: bound 0.5 * 3.4e10 = 1.7e10; a std equal to the bound is refused
    ("elastic_modulus_std_pa", "elastic_modulus_pa", 3.4e10, 1.7e10,
     "Input should be in (0, 1e+11] and below 0.5 * elastic_modulus_pa = 1.7e+10"),
    ("elastic_modulus_std_pa", "elastic_modulus_pa", 3.4e10, 2.0e10,
     "Input should be in (0, 1e+11] and below 0.5 * elastic_modulus_pa = 1.7e+10"),
    # damping 0.02: bound 0.5 * 0.02 = 0.01
    ("damping_ratio_std", "damping_ratio", 0.02, 0.01,
     "Input should be in (0, 0.05] and below 0.5 * damping_ratio = 0.01"),
    ("damping_ratio_std", "damping_ratio", 0.02, 0.03,
     "Input should be in (0, 0.05] and below 0.5 * damping_ratio = 0.01"),
])
def test_std_not_below_half_the_mean_is_422(
    client: TestClient, field: str, mean_name: str, mean: float, std: float, message: str
) -> None:
    message = f"{field}: {message}"
    resp = client.post("/v1/bridges", json={**NEW, mean_name: mean, field: std}, headers=ADMIN)
    assert resp.status_code == 422
    assert resp.json()["detail"] == message
    assert resp.json()["fields"][0]["field"] == field
    resp = client.patch("/v1/bridges/paper-23m", json={mean_name: mean, field: std},
                        headers=ADMIN)
    assert resp.status_code == 422
    assert error_of(resp) == ("validation_error", message)
    bridge = client.get("/v1/bridges/paper-23m").json()
    assert (bridge["elastic_modulus_pa"], bridge["damping_ratio"]) == (3.45e10, 0.02), (
        "a refused update changes nothing")


def test_patch_std_is_checked_against_the_stored_mean(client: TestClient) -> None:
    # paper-23m: E 3.45e10 -> bound 0.5 * 3.45e10 = 1.725e10; damping 0.02 -> 0.01
    resp = client.patch("/v1/bridges/paper-23m", json={"elastic_modulus_std_pa": 1.8e10},
                        headers=ADMIN)
    assert resp.status_code == 422
    assert resp.json()["detail"] == (
        "elastic_modulus_std_pa: Input should be in (0, 1e+11] and below 0.5 * "
        "elastic_modulus_pa = 1.725e+10")
    resp = client.patch("/v1/bridges/paper-23m",
                        json={"elastic_modulus_std_pa": 1.7e10, "damping_ratio_std": 0.0099},
                        headers=ADMIN)
    assert resp.status_code == 200, resp.text
    assert (resp.json()["elastic_modulus_std_pa"], resp.json()["damping_ratio_std"]) == (
        1.7e10, 0.0099)
    stored = client.get("/v1/bridges/paper-23m").json()
    assert (stored["elastic_modulus_std_pa"], stored["damping_ratio_std"]) == (1.7e10, 0.0099)


def test_patch_mean_keeps_the_stored_std(client: TestClient) -> None:
    resp = client.patch("/v1/bridges/paper-23m",
                        json={"elastic_modulus_pa": 3.0e10, "damping_ratio": 0.025},
                        headers=ADMIN)
    assert resp.status_code == 200, resp.text
    body = resp.json()
    # kept: 2.76e9 and 0.003, not 0.08 * 3.0e10 = 2.4e9 and 0.15 * 0.025 = 0.00375
    assert (body["elastic_modulus_pa"], body["elastic_modulus_std_pa"]) == (3.0e10, 2.76e9)
    assert (body["damping_ratio"], body["damping_ratio_std"]) == (0.025, 0.003)
    stored = client.get("/v1/bridges/paper-23m").json()
    assert (stored["elastic_modulus_std_pa"], stored["damping_ratio_std"]) == (2.76e9, 0.003)


def test_patch_mean_below_twice_the_kept_std_asks_for_the_std(client: TestClient) -> None:
    # stored std 2.76e9; new E 5e9 -> bound 0.5 * 5e9 = 2.5e9 < 2.76e9
    resp = client.patch("/v1/bridges/paper-23m", json={"elastic_modulus_pa": 5e9},
                        headers=ADMIN)
    assert resp.status_code == 422
    assert resp.json()["detail"] == (
        "elastic_modulus_std_pa: the stored value 2.76e+09 is not valid for the new "
        "elastic_modulus_pa (Input should be in (0, 1e+11] and below 0.5 * elastic_modulus_pa "
        "= 2.5e+09); send elastic_modulus_std_pa too")
    # stored std 0.003; new damping 0.005 -> bound 0.5 * 0.005 = 0.0025 < 0.003
    resp = client.patch("/v1/bridges/paper-23m", json={"damping_ratio": 0.005}, headers=ADMIN)
    assert resp.status_code == 422
    assert resp.json()["detail"] == (
        "damping_ratio_std: the stored value 0.003 is not valid for the new damping_ratio "
        "(Input should be in (0, 0.05] and below 0.5 * damping_ratio = 0.0025); send "
        "damping_ratio_std too")
    stored = client.get("/v1/bridges/paper-23m").json()
    assert (stored["elastic_modulus_pa"], stored["damping_ratio"]) == (3.45e10, 0.02)
    resp = client.patch("/v1/bridges/paper-23m",
                        json={"elastic_modulus_pa": 5e9, "elastic_modulus_std_pa": 4e8,
                              "damping_ratio": 0.005, "damping_ratio_std": 0.00075},
                        headers=ADMIN)
    assert resp.status_code == 200, resp.text
    body = resp.json()
    assert (body["elastic_modulus_pa"], body["elastic_modulus_std_pa"]) == (5e9, 4e8)
    assert (body["damping_ratio"], body["damping_ratio_std"]) == (0.005, 0.00075)


def test_zero_damping_has_no_valid_std(client: TestClient) -> None:
    # default 0.15 * 0 = 0 is outside (0, 0.05] and not below 0.5 * 0 = 0
    resp = client.post("/v1/bridges", json={**NEW, "damping_ratio": 0}, headers=ADMIN)
    assert resp.status_code == 422
    assert resp.json()["detail"] == (
        "damping_ratio_std: Input should be in (0, 0.05] and below 0.5 * damping_ratio = 0")


@pytest.mark.parametrize("value", ["2.76e9", True, [2.76e9]])
def test_std_numbers_are_strict(client: TestClient, value: object) -> None:
    for field in ("elastic_modulus_std_pa", "damping_ratio_std"):
        resp = client.post("/v1/bridges", json={**NEW, field: value}, headers=ADMIN)
        assert resp.status_code == 422, resp.text
        assert resp.json()["fields"][0]["field"] == field
        resp = client.patch("/v1/bridges/paper-23m", json={field: value}, headers=ADMIN)
        assert resp.status_code == 422, resp.text
        assert resp.json()["fields"][0]["field"] == field
