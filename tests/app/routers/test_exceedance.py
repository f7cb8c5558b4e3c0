"""POST /v1/exceedance: Monte Carlo probability, honest zero-exceedance bound, caps."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scipy import stats

from app.surrogate import Surrogate
from tests.app.problems import error_of

BASE = {"bridge_id": "paper-23m", "n_samples": 20_000, "seed": 1}


def test_zero_exceedances_give_a_one_sided_bound(client: TestClient) -> None:
    resp = client.post("/v1/exceedance", json=BASE)
    assert resp.status_code == 200, resp.text
    body = resp.json()
    assert body["n_exceedances"] == 0 and body["probability"] == 0.0
    bound = 1 - 0.05 ** (1 / 20_000)
    assert math.isclose(body["confidence_interval"]["high"], bound, rel_tol=1e-12)
    assert body["confidence_interval"]["one_sided"] is True
    assert math.isclose(bound * 20_000, 3.0, rel_tol=0.01), "rule of three"
    assert body["reliability_index_is_bound"] is True
    assert math.isclose(body["reliability_index"], -stats.norm.ppf(bound), rel_tol=1e-9)
    assert body["statement"].startswith(
        "No exceedance of max_midspan_displacement_m > 0.0144375 in 20000 samples: P < 1.50e-04"
    )
    assert math.isclose(body["limit"], 23.1 / 1600)
    assert sum(body["histogram"]["counts"]) == 20_000
    assert set(body["distributions"]) == {"elastic_modulus_pa", "damping_ratio",
                                          "carbody_mass_kg", "speed_kmh"}


def test_exceedances_counted_with_clopper_pearson(client: TestClient) -> None:
    first = client.post("/v1/exceedance", json={**BASE, "limit": 1.0e-3}).json()
    k, n = first["n_exceedances"], first["n_samples"]
    assert 0 < k < n
    assert first["probability"] == k / n
    ci = first["confidence_interval"]
    assert math.isclose(ci["low"], stats.beta.ppf(0.025, k, n - k + 1), rel_tol=1e-9)
    assert math.isclose(ci["high"], stats.beta.ppf(0.975, k + 1, n - k), rel_tol=1e-9)
    assert math.isclose(first["reliability_index"], -stats.norm.ppf(k / n), rel_tol=1e-9)
    again = client.post("/v1/exceedance", json={**BASE, "limit": 1.0e-3}).json()
    assert again["n_exceedances"] == k, "same seed, same answer"


def test_distribution_overrides(client: TestClient) -> None:
    fixed = {"speed_kmh": {"distribution": "fixed", "value": 300},
             "elastic_modulus_pa": {"distribution": "lognormal", "mean": 3.45e10, "std": 1e9},
             "damping_ratio": {"distribution": "truncated_normal", "mean": 0.02, "std": 0.01,
                               "low": 0.01, "high": 0.03},
             "carbody_mass_kg": {"distribution": "uniform", "low": 40000, "high": 41000}}
    body = client.post("/v1/exceedance", json={**BASE, "variables": fixed,
                                                "response": "max_deck_acceleration_m_s2"}).json()
    assert body["response"] == "max_deck_acceleration_m_s2" and body["limit"] == 5.0
    assert body["distributions"]["speed_kmh"] == {"distribution": "fixed", "value": 300.0}
    assert body["out_of_domain_fraction"] == 0.0


def test_samples_outside_training_range_are_reported(client: TestClient) -> None:
    wide = {"speed_kmh": {"distribution": "uniform", "low": 100, "high": 200}}
    body = client.post("/v1/exceedance", json={**BASE, "variables": wide}).json()
    assert body["out_of_domain_fraction"] > 0.99
    assert body["warnings"][0].endswith("of the samples lie outside the model's training ranges")


def test_caps_and_bad_distributions(client: TestClient) -> None:
    resp = client.post("/v1/exceedance", json={**BASE, "n_samples": 3_000_000})
    assert resp.status_code == 422
    assert error_of(resp) == (
        "validation_error", "n_samples: 3000000 above the allowed maximum 2000000")
    bad = {"speed_kmh": {"distribution": "uniform", "low": 300, "high": 200}}
    resp = client.post("/v1/exceedance", json={**BASE, "variables": bad})
    assert resp.status_code == 422
    assert resp.json()["detail"] == "variables.speed_kmh.uniform: Value error, low must be < high"
    resp = client.post("/v1/exceedance", json={**BASE, "variables": {"wind": {
        "distribution": "fixed", "value": 1}}})
    assert resp.status_code == 422
    assert resp.json()["fields"][0]["field"] == "variables.wind.[key]"


def test_distributions_giving_impossible_inputs_are_422(client: TestClient) -> None:
    cases = [
        # median exp(mu) = 1e-400: every sample underflows to 0 km/h
        ({"speed_kmh": {"distribution": "lognormal", "mean": 1e-200, "std": 1.0}},
         "variables.speed_kmh: the lognormal distribution puts 100.00% of its probability "
         "outside the physically possible range (0, 600]"),
        ({"speed_kmh": {"distribution": "lognormal", "mean": 5e-324, "std": 1.0}},
         "variables.speed_kmh.lognormal: mean and std give no finite log-normal parameters"),
        # P(damping < 0.001) = Phi(-0.019 / 0.02) = 17.11 %
        ({"damping_ratio": {"distribution": "normal", "mean": 0.02, "std": 0.02}},
         "variables.damping_ratio: the normal distribution puts 17.11% of its probability "
         "outside the physically possible range [0.001, 0.5) (at most 1% is cut off)"),
        ({"damping_ratio": {"distribution": "uniform", "low": 0.4, "high": 0.6}},
         "variables.damping_ratio: uniform [0.4, 0.6] reaches outside the physically "
         "possible range [0.001, 0.5)"),
        ({"speed_kmh": {"distribution": "fixed", "value": 0}},
         "variables.speed_kmh: value 0 is outside the physically possible range (0, 600]"),
        ({"speed_kmh": {"distribution": "fixed", "value": -300}},
         "variables.speed_kmh: value -300 is outside the physically possible range (0, 600]"),
        ({"carbody_mass_kg": {"distribution": "normal", "mean": -1e13, "std": 1}},
         "variables.carbody_mass_kg: the normal distribution has no probability inside the "
         "physically possible range (0, 200000]"),
    ]
    for variables, detail in cases:
        resp = client.post("/v1/exceedance", json={**BASE, "variables": variables})
        assert resp.status_code == 422, (variables, resp.text)
        assert resp.json()["error"] == "validation_error"
        assert resp.json()["detail"].startswith(detail), resp.json()["detail"]


def test_non_finite_predictions_are_refused_not_counted(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = Surrogate.predict_bulk

    def broken(self: Surrogate, x: np.ndarray, fields: Sequence[str]) -> dict[str, np.ndarray]:
        pred = real(self, x, fields)
        nan = x[:, 3] > 305.0  # about 16 % of the Table 3 speeds
        for name in ("expected", "log_location", "log_scale"):
            if name in pred:
                pred[name][nan] = np.nan
        return pred

    monkeypatch.setattr(Surrogate, "predict_bulk", broken)
    for scatter in (True, False):
        resp = client.post("/v1/exceedance", json={**BASE, "limit": 1e-4,
                                                    "include_irregularity_scatter": scatter})
        assert resp.status_code == 422, resp.text
        detail = resp.json()["detail"]
        assert detail.startswith("variables: model paper-23m/1 gives no finite "
                                 "max_midspan_displacement_m for "), detail
        assert detail.endswith("of 20000 samples; the input distributions reach far outside "
                               "its validated domain")


#: The paper point (Table 3 means, mid car-body mass) as fixed inputs.
PAPER_POINT = {"elastic_modulus_pa": 3.45e10, "damping_ratio": 0.02, "carbody_mass_kg": 44000.0,
               "speed_kmh": 300.0}
WHEEL = "max_wheel_unloading_rate"


def test_scatter_raises_the_probability_near_the_limit(client: TestClient) -> None:
    query = {**BASE, "response": WHEEL}
    pure = client.post("/v1/exceedance",
                       json={**query, "include_irregularity_scatter": False}).json()
    limit = pure["quantiles"]["0.99"]
    pure = client.post("/v1/exceedance", json={**query, "limit": limit,
                                                "include_irregularity_scatter": False}).json()
    mixed = client.post("/v1/exceedance", json={**query, "limit": limit}).json()
    assert pure["irregularity_scatter_included"] is False
    assert mixed["irregularity_scatter_included"] is True
    assert pure["irregularity_scatter_cov"] == pytest.approx(mixed["irregularity_scatter_cov"],
                                                             rel=0.05)
    assert 0.2 < mixed["irregularity_scatter_cov"] < 0.8, "the card's passage scatter of dP/P"
    assert 0.005 < pure["probability"] < 0.015, "limit at the pure response's 99 % quantile"
    assert mixed["confidence_interval"]["low"] > 5 * pure["confidence_interval"]["high"]


def test_scatter_probability_matches_the_lognormal_closed_form(client: TestClient) -> None:
    passage = {"bridge_id": "paper-23m", **PAPER_POINT}
    answer = next(r for r in client.post("/v1/passages", json=passage).json()["responses"]
                  if r["name"] == WHEEL)
    low, high = answer["interval_90"]
    mu = 0.5 * math.log(low * high)
    sigma = math.log(high / low) / (2 * stats.norm.ppf(0.95))
    limit = 1.25 * answer["value"]
    fixed = {name: {"distribution": "fixed", "value": v} for name, v in PAPER_POINT.items()}
    query = {**BASE, "n_samples": 50_000, "response": WHEEL, "limit": limit, "variables": fixed}
    body = client.post("/v1/exceedance", json=query).json()
    expected = 1 - stats.norm.cdf((math.log(limit) - mu) / sigma)
    tolerance = 4 * math.sqrt(expected * (1 - expected) / 50_000)  # 4 binomial std errors
    assert abs(body["probability"] - expected) < tolerance, (body["probability"], expected)
    assert math.isclose(body["mean"], math.exp(mu + sigma**2 / 2), rel_tol=0.01)
    assert math.isclose(body["std"], answer["std"], rel_tol=0.03)
    # sampling runs the float32 graph: equal to the float64 passage answer within 1e-5
    assert math.isclose(body["irregularity_scatter_cov"], answer["scatter_cov"], rel_tol=1e-5)
    assert body["surrogate_log_std"] == answer["surrogate_log_std"]
    pure = client.post("/v1/exceedance",
                       json={**query, "include_irregularity_scatter": False}).json()
    assert pure["n_exceedances"] == 0, "the expected value is below 1.25 x itself"
    assert math.isclose(pure["mean"], answer["value"], rel_tol=1e-5)
    assert pure["std"] < 1e-12 * answer["value"], "fixed inputs, no scatter"
