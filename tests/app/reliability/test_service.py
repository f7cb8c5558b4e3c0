"""POST /v1/reliability, /v1/sensitivity and GET speed-limits on the shipped surrogate.

Every probability is compared with an independent estimate: another sampling method, an
adaptive quadrature of the same model written out here, or a nested Monte Carlo.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scipy import integrate, stats

from app.main import create_app
from app.settings import Settings
from app.surrogate import Surrogate
from tests.app.conftest import ADMIN, SHIPPED_MODELS

BRIDGE = "paper-23m"
DISPLACEMENT = "max_midspan_displacement_m"
#: A displacement limit (m) where P per passage is about 1.2e-3 on the bridge's default state.
LIMIT_1E3 = 0.00115
MODEL = Surrogate(SHIPPED_MODELS / BRIDGE / "1")


@pytest.fixture
def shipped(make_settings: Callable[..., Settings]) -> Iterator[TestClient]:
    """The service on a fresh SQLite file with the shipped models/ tree."""
    with TestClient(create_app(make_settings(models_dir=SHIPPED_MODELS))) as client:
        yield client


def _one(client: TestClient, **body: object) -> dict:
    resp = client.post("/v1/reliability", json={"bridge_id": BRIDGE, "seed": 0, **body})
    assert resp.status_code == 200, resp.text
    (result,) = resp.json()["results"]
    return result


def _overlap(a: dict, b: dict) -> bool:
    ia, ib = a["confidence_interval"], b["confidence_interval"]
    return ia["low"] <= ib["high"] and ib["low"] <= ia["high"]


def test_crude_importance_and_subset_agree_near_1e_3(shipped: TestClient) -> None:
    common = {"criterion": DISPLACEMENT, "limit": LIMIT_1E3}
    crude = _one(shipped, method="crude_monte_carlo", **common)
    sampled = _one(shipped, method="importance_sampling", **common)
    subset = _one(shipped, method="subset_simulation", **common)
    assert 5e-4 < crude["probability"] < 2e-3
    for a, b in ((crude, sampled), (crude, subset), (sampled, subset)):
        assert _overlap(a, b), (a["method"], a["confidence_interval"], b["method"],
                                b["confidence_interval"])
    assert sampled["cov"] <= 0.05 and crude["cov"] <= 0.05
    # importance sampling (with the 60 000-point directional search) needs fewer evaluations
    assert sampled["n_evaluations"] * 3 < crude["n_evaluations"]
    assert math.isclose(sum(sampled["importance_factors"].values()), 1.0, rel_tol=1e-9)
    assert crude["reliability_index"] == pytest.approx(
        -stats.norm.ppf(crude["probability"]), rel=1e-9)


def test_auto_reaches_the_target_cov_far_in_the_tail(shipped: TestClient) -> None:
    """P about 1.5e-12 (displacement > 1.65 mm): importance sampling at CoV <= 0.05, equal to
    the period rule with N = 1 (the two quadratures bracket it) within 15 %."""
    result = _one(shipped, criterion=DISPLACEMENT, limit=0.00165, target_cov=0.05,
                  passages_per_year=1)
    assert result["method"] == "importance_sampling"
    assert result["cov"] <= 0.05
    assert 1e-13 < result["probability"] < 1e-11
    assert result["period"]["probability"] == pytest.approx(result["probability"], rel=0.15)
    assert result["design_point_in_domain"] is False  # E far below the training range


def test_one_passage_period_equals_the_per_passage_probability(shipped: TestClient) -> None:
    """The period quadrature (Gauss-Hermite, z_a exact) with N = 1 against importance sampling."""
    for limit in (LIMIT_1E3, 0.0013):
        result = _one(shipped, criterion=DISPLACEMENT, limit=limit,
                      method="importance_sampling", target_cov=0.03, passages_per_year=1)
        ci = result["confidence_interval"]
        assert ci["low"] <= result["period"]["probability"] <= ci["high"], (limit, result)


def test_period_probability_against_adaptive_quadrature(shipped: TestClient) -> None:
    """E random, the rest fixed: P_T = E_{E, z_e}[1 - (1 - Phi((mu + s_e z_e - ln L)/s_a))^N]
    by scipy's adaptive dblquad on the model itself, against the service's Gauss-Hermite."""
    limit, n = 0.45, 36_500.0
    fixed = {"damping_ratio": 0.02, "carbody_mass_kg": 44_000.0, "speed_kmh": 300.0}
    variables = {k: {"distribution": "fixed", "value": v} for k, v in fixed.items()}
    result = _one(shipped, criterion="max_wheel_unloading_rate", limit=limit,
                  variables=variables, passages_per_year=n, method="form")
    col = MODEL.outputs.index("max_wheel_unloading_rate")
    sigma_e = MODEL.card.output("max_wheel_unloading_rate").surrogate_log_std
    names = [f.name for f in MODEL.features]

    def hit(z_e: float, u_e: float) -> float:
        row = np.array([[3.45e10 + 2.76e9 * u_e if k == "elastic_modulus_pa" else fixed[k]
                         for k in names]])
        pred = MODEL.predict(row)
        p = stats.norm.cdf((pred.log_location[0, col] + sigma_e * z_e - math.log(limit))
                           / pred.log_scale_passage[0, col])
        return -math.expm1(n * math.log1p(-p)) * stats.norm.pdf(u_e) * stats.norm.pdf(z_e)

    expected, _ = integrate.dblquad(hit, -8, 8, -8, 8, epsrel=1e-4)
    assert 1e-6 < expected < 0.5
    assert result["period"]["probability"] == pytest.approx(expected, rel=0.02)


def test_the_bridge_state_drives_the_defaults(shipped: TestClient) -> None:
    body = {"criterion": DISPLACEMENT, "limit": 0.00085, "method": "crude_monte_carlo"}
    before = _one(shipped, **body)
    patch = {"elastic_modulus_pa": 2.8e10, "damping_ratio": 0.012}
    assert shipped.patch(f"/v1/bridges/{BRIDGE}", json=patch, headers=ADMIN).status_code == 200
    resp = shipped.post("/v1/reliability", json={"bridge_id": BRIDGE, "seed": 0, **body})
    dists = resp.json()["distributions"]
    # the std stays the stored one (0.08 * 34.5 GPa), the mean is the inspected value
    assert dists["elastic_modulus_pa"] == {"distribution": "normal", "mean": 2.8e10,
                                           "std": pytest.approx(2.76e9)}
    assert dists["damping_ratio"]["mean"] == 0.012
    after = resp.json()["results"][0]
    assert after["probability"] > 3 * before["probability"]
    exceedance = shipped.post("/v1/exceedance", json={"bridge_id": BRIDGE, "n_samples": 10_000,
                                                      "seed": 0}).json()
    assert exceedance["distributions"]["elastic_modulus_pa"]["mean"] == 2.8e10
    table3 = shipped.post("/v1/reliability", json={"bridge_id": BRIDGE, "seed": 0,
                                                   "preset": "paper_table3", **body}).json()
    assert table3["distributions"]["elastic_modulus_pa"]["mean"] == 3.45e10
    assert table3["results"][0]["probability"] == pytest.approx(before["probability"],
                                                                rel=0.1)


def test_all_criteria_and_the_system_bounds(shipped: TestClient) -> None:
    resp = shipped.post("/v1/reliability", json={"bridge_id": BRIDGE, "seed": 0,
                                                 "passages_per_year": 36_500})
    assert resp.status_code == 200, resp.text
    body = resp.json()
    names = [r["criterion"] for r in body["results"]]
    assert names == list(MODEL.outputs)
    probs = [r["probability"] for r in body["results"]]
    system = body["system"]
    assert system["probability_lower"] == max(probs)
    assert system["probability_upper"] == pytest.approx(min(1.0, sum(probs)))
    # the independent-scatter estimate lies inside the bounds (the quadrature and the sampled
    # per-criterion probabilities differ by their CoV, 5 %)
    assert 0.9 * system["probability_lower"] <= system["probability"] <= \
        1.1 * system["probability_upper"]
    by_name = {r["criterion"]: r for r in body["results"]}
    uls = by_name["max_wheel_unloading_rate"]["period"]
    assert uls["limit_state_class"] == "ULS" and uls["target_reliability_index"] == 4.7
    assert uls["meets_target"] == (uls["reliability_index"] >= 4.7)
    sls = by_name[DISPLACEMENT]["period"]
    assert sls["limit_state_class"] == "SLS" and sls["target_reliability_index"] == 2.9
    comfort = by_name["max_carbody_vertical_acceleration_m_s2"]["period"]
    assert comfort["target_reliability_index"] is None and comfort["meets_target"] is None
    # P_T <= N * p (union bound). P_T comes from the quadrature's p, the reported p is sampled:
    # they differ by the estimate's error, so the bound holds to 4 standard deviations (CoV)
    for r in body["results"]:
        if r["probability"] > 1e-12:
            slack = 1.0 + 4.0 * (r["cov"] if r["cov"] is not None else 0.05)
            assert r["period"]["probability"] <= 36_500 * r["probability"] * slack, r


def test_fifty_year_targets(shipped: TestClient) -> None:
    result = _one(shipped, criterion="max_derailment_coefficient", method="form",
                  passages_per_year=36_500, years=50)
    assert result["period"]["target_reliability_index"] == 3.8
    assert result["period"]["n_passages"] == 36_500 * 50


@pytest.mark.parametrize(("body", "detail"), [
    ({"variables": {"speed_kmh": {"distribution": "fixed", "value": -300}}},
     "variables.speed_kmh: value -300 is outside the physically possible range (0, 600]"),
    ({"criterion": "all", "limit": 0.001}, "limit: an override needs one criterion"),
    ({"passages_per_year": 100, "include_irregularity_scatter": False},
     "passages_per_year: the period probability needs include_irregularity_scatter"),
    ({"strict": True, "variables": {"elastic_modulus_pa": {"distribution": "normal",
                                                           "mean": 3.45e10, "std": 1e10}}},
     "variables: "),
])
def test_bad_queries_are_422(shipped: TestClient, body: dict, detail: str) -> None:
    resp = shipped.post("/v1/reliability", json={"bridge_id": BRIDGE, **body})
    assert resp.status_code == 422, resp.text
    assert detail in resp.json()["detail"]


def test_out_of_domain_mass_is_the_analytic_one(shipped: TestClient) -> None:
    wide = {"elastic_modulus_pa": {"distribution": "normal", "mean": 3.45e10, "std": 1e10}}
    resp = shipped.post("/v1/reliability", json={"bridge_id": BRIDGE, "criterion": DISPLACEMENT,
                                                 "method": "form", "variables": wide})
    box = {f.name: (f.min, f.max) for f in MODEL.features}
    dists = {"elastic_modulus_pa": stats.norm(3.45e10, 1e10),
             "damping_ratio": stats.truncnorm(-0.02 / 0.003, (0.5 - 0.02) / 0.003, 0.02, 0.003),
             "carbody_mass_kg": stats.uniform(40_000, 8_000), "speed_kmh": stats.norm(300, 5)}
    inside = np.prod([d.cdf(box[k][1]) - d.cdf(box[k][0]) for k, d in dists.items()])
    # the normal E is cut at the physical 1 GPa: P(E < 1e9) = Phi(-3.35) is taken out
    inside /= 1 - dists["elastic_modulus_pa"].cdf(1e9)
    assert resp.json()["out_of_domain_fraction"] == pytest.approx(1 - inside, rel=1e-3)
    assert resp.json()["truncated_mass"]["elastic_modulus_pa"] == pytest.approx(
        dists["elastic_modulus_pa"].cdf(1e9), rel=1e-3)


def test_sobol_first_order_index_of_e_against_a_nested_monte_carlo(shipped: TestClient) -> None:
    """S_E = Var(E[y | E]) / Var(y), brute force over the model, against the Saltelli answer."""
    resp = shipped.post("/v1/sensitivity", json={"bridge_id": BRIDGE, "seed": 0,
                                                 "n_samples": 16_384})
    assert resp.status_code == 200, resp.text
    body = resp.json()
    rng = np.random.default_rng(1)
    outer, inner = 400, 400
    e = rng.normal(3.45e10, 2.76e9, outer)
    rows = np.column_stack([
        np.repeat(e, inner), np.clip(rng.normal(0.02, 0.003, outer * inner), 1e-9, None),
        rng.uniform(40_000, 48_000, outer * inner), rng.normal(300, 5, outer * inner)])
    pred = MODEL.predict(rows)
    col = MODEL.outputs.index(DISPLACEMENT)
    y = np.exp(pred.log_location[:, col]
               + pred.log_scale[:, col] * rng.standard_normal(outer * inner))
    s_e = y.reshape(outer, inner).mean(axis=1).var() / y.var()
    index = body["indices"]["elastic_modulus_pa"]["first_order"]
    # the nested estimate carries its own sampling error (about 0.03 here)
    assert index["low"] - 0.05 <= s_e <= index["high"] + 0.05, (index, s_e)
    assert s_e > 0.5
    for name, value in body["indices"].items():
        assert value["total"]["estimate"] >= value["first_order"]["estimate"] - 0.05, name
    assert set(body["indices"]) == {f.name for f in MODEL.features} | {"passage_scatter"}


def test_speed_limits_are_consistent_with_the_curves(shipped: TestClient) -> None:
    resp = shipped.get(f"/v1/bridges/{BRIDGE}/speed-limits")
    assert resp.status_code == 200, resp.text
    body = resp.json()
    speeds = body["speeds_kmh"]
    assert speeds[0] == 200 and speeds[-1] == 380 and all(
        b - a == 5 for a, b in zip(speeds, speeds[1:], strict=False))
    targeted = [c for c in body["criteria"] if c["target_reliability_index"] is not None]
    for curve in targeted:
        beta = [math.inf if b is None else b for b in curve["reliability_index"]]
        limit = curve["max_speed_kmh"]
        k = speeds.index(limit) + 1 if limit is not None else 0
        assert all(b >= curve["target_reliability_index"] for b in beta[:k]), curve
        if k < len(speeds):
            assert beta[k] < curve["target_reliability_index"], curve
    governing = min(targeted, key=lambda c: -1 if c["max_speed_kmh"] is None
                    else c["max_speed_kmh"])
    assert body["speed_limit_kmh"] == governing["max_speed_kmh"]
    # a fixed speed in /v1/reliability gives the same one-year index
    probe = speeds[len(speeds) // 2]
    curve = next(c for c in targeted if c["criterion"] == "max_wheel_unloading_rate")
    result = _one(shipped, criterion="max_wheel_unloading_rate", method="form",
                  passages_per_year=36_500,
                  variables={"speed_kmh": {"distribution": "fixed", "value": probe}})
    assert result["period"]["reliability_index"] == pytest.approx(
        curve["reliability_index"][speeds.index(probe)], rel=1e-9)
    weaker = shipped.get(f"/v1/bridges/{BRIDGE}/speed-limits",
                         params={"passages_per_year": 365_000}).json()
    for a, b in zip(weaker["criteria"], body["criteria"], strict=True):
        if a["max_speed_kmh"] is not None and b["max_speed_kmh"] is not None:
            assert a["max_speed_kmh"] <= b["max_speed_kmh"]
