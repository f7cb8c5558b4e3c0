"""Monitoring through the HTTP API on the committed car31 streams and the shipped model.

The streams (``models/paper-23m/streams``) are real car31 simulations with 2 % sensor noise
at E = 1, 0.9 and 0.85 x the nominal 34.5 GPa (``python -m simcore stream``).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN, SHIPPED_MODELS
from tests.app.modelfactory import build_model

STREAMS = SHIPPED_MODELS / "paper-23m" / "streams"
BRIDGE = "/v1/bridges/paper-23m"


def stream(name: str) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Passage requests and metadata of a committed stream."""
    path = STREAMS / f"{name}.jsonl"
    meta = json.loads(path.with_suffix(".json").read_text())
    return [json.loads(line) for line in path.read_text().splitlines()], meta


def post_all(c: TestClient, passages: list[dict[str, Any]], chunk: int = 50) -> list[dict]:
    out: list[dict] = []
    for i in range(0, len(passages), chunk):
        resp = c.post("/v1/passages/batch", json={"passages": passages[i:i + chunk]})
        assert resp.status_code == 201, resp.text
        out += resp.json()["passages"]
    return out


@pytest.fixture
def shipped(make_settings: Callable[..., Settings]) -> Callable[[], TestClient]:
    """A factory of clients on one database with the shipped model (call again to restart)."""
    settings = make_settings(models_dir=SHIPPED_MODELS)
    return lambda: TestClient(create_app(settings))


@pytest.fixture
def client(shipped: Callable[[], TestClient]) -> Iterator[TestClient]:
    with shipped() as c:
        yield c


def covers(estimate: dict[str, Any], value: float) -> bool:
    lo, hi = estimate["ci95"]
    return bool(lo <= value <= hi)


def test_the_healthy_stream_raises_no_alert_and_the_posterior_covers_the_true_e(
    client: TestClient,
) -> None:
    passages, meta = stream("healthy-n200-seed401")
    answers = post_all(client, passages)
    assert all(a["monitored"] for a in answers)
    assert client.get(f"{BRIDGE}/alerts").json() == []
    state = client.get(f"{BRIDGE}/state").json()
    assert state["n_passages"] == 200 and state["open_alerts"] == 0
    e = state["elastic_modulus_pa"]
    assert covers(e, meta["true_elastic_modulus_pa"]), e
    assert e["identified"] and e["std"] < 0.5 * e["prior_std"]
    assert {t["output"] for t in state["drift_tests"]} == set(passages[0]["measured"])


@pytest.mark.parametrize("name", ["e090-n200-seed402", "e085-n200-seed403"])
def test_a_damaged_stream_raises_an_alert_within_30_passages_and_the_posterior_finds_e(
    client: TestClient, name: str
) -> None:
    passages, meta = stream(name)
    answers = post_all(client, passages)
    alerts = client.get(f"{BRIDGE}/alerts", params={"status": "open"}).json()
    upper = [a for a in alerts if a["output"] == "max_midspan_displacement_m"
             and a["direction"] == "upper"]
    assert len(upper) == 1, alerts  # one open alert; later crossings count in it
    first = [a["id"] for a in answers].index(upper[0]["passage_id"])
    assert first < 30, f"detected at passage {first + 1}"
    assert upper[0]["n_crossings"] > 1
    e = client.get(f"{BRIDGE}/state").json()["elastic_modulus_pa"]
    truth = meta["true_elastic_modulus_pa"]
    assert covers(e, truth), (e, truth)
    assert abs(e["mean"] / truth - 1) < 0.03


def audited(caplog: pytest.LogCaptureFixture, event: str) -> list[dict[str, object]]:
    """The audit members of the ``event`` lines logged so far."""
    return [r.audit for r in caplog.records  # type: ignore[attr-defined]
            if r.name == "bridgesafe.audit" and r.audit["event"] == event]  # type: ignore[attr-defined]


def test_adopting_the_posterior_changes_later_predictions(
        client: TestClient, caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level("INFO", logger="bridgesafe.audit")
    passages, _ = stream("e090-n200-seed402")
    post_all(client, passages[:100])
    before = client.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300.0})
    learnt = client.get(f"{BRIDGE}/state").json()["elastic_modulus_pa"]
    assert client.post(f"{BRIDGE}/state/adopt").status_code == 401  # admin only
    resp = client.post(f"{BRIDGE}/state/adopt", json={"note": "test"}, headers=ADMIN)
    assert resp.status_code == 201, resp.text
    adoption = resp.json()
    [line] = audited(caplog, "state.adopted")
    assert line["adoption_id"] == adoption["id"] and line["adopted"] == adoption["adopted"]
    assert adoption["adopted"]["elastic_modulus_pa"] == pytest.approx(learnt["mean"])
    assert adoption["previous"]["elastic_modulus_pa"] == 34.5e9 and adoption["n_passages"] == 100
    bridge = client.get(BRIDGE).json()
    assert bridge["elastic_modulus_pa"] == pytest.approx(learnt["mean"])
    assert bridge["elastic_modulus_std_pa"] == pytest.approx(learnt["std"])
    after = client.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300.0})
    assert after.json()["inputs"]["elastic_modulus_pa"] == pytest.approx(learnt["mean"])

    def disp(resp: Any) -> float:
        return next(r["value"] for r in resp.json()["responses"]
                    if r["name"] == "max_midspan_displacement_m")

    # the same as asking explicitly at the adopted state; a softer girder deflects more
    explicit = client.post("/v1/passages", json={
        "bridge_id": "paper-23m", "speed_kmh": 300.0,
        "elastic_modulus_pa": adoption["adopted"]["elastic_modulus_pa"],
        "damping_ratio": adoption["adopted"]["damping_ratio"]})
    assert disp(after) == pytest.approx(disp(explicit), rel=1e-12)
    assert disp(after) > 1.05 * disp(before)
    state = client.get(f"{BRIDGE}/state").json()
    assert state["n_passages"] == 0 and len(state["adoptions"]) == 1
    assert state["elastic_modulus_pa"]["prior_mean"] == pytest.approx(learnt["mean"], rel=1e-3)
    assert client.post(f"{BRIDGE}/state/adopt", headers=ADMIN).status_code == 409  # nothing new


def test_alerts_and_state_survive_a_restart(shipped: Callable[[], TestClient]) -> None:
    passages, _ = stream("e085-n200-seed403")
    with shipped() as c:
        post_all(c, passages[:73])
        state = c.get(f"{BRIDGE}/state").json()
        alerts = c.get(f"{BRIDGE}/alerts").json()
    with shipped() as c:
        assert c.get(f"{BRIDGE}/alerts").json() == alerts
        again = c.get(f"{BRIDGE}/state").json()
        assert again["drift_tests"] == state["drift_tests"]
        assert again["n_passages"] == 73
        assert again["epoch_started_at"] == state["epoch_started_at"]
        assert again["epoch_started_at"].endswith("Z") and alerts[0]["raised_at"].endswith("Z")
        assert again["elastic_modulus_pa"]["mean"] == pytest.approx(
            state["elastic_modulus_pa"]["mean"], rel=1e-9)
        post_all(c, passages[73:80])
        assert c.get(f"{BRIDGE}/state").json()["n_passages"] == 80


def test_acknowledging_an_alert(client: TestClient, caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level("INFO", logger="bridgesafe.audit")
    passages, _ = stream("e090-n200-seed402")
    post_all(client, passages[:20])
    alert = client.get(f"{BRIDGE}/alerts").json()[0]
    url = f"{BRIDGE}/alerts/{alert['id']}/acknowledge"
    assert client.post(url).status_code == 401
    resp = client.post(url, json={"note": "inspected"}, headers=ADMIN)
    assert resp.status_code == 200
    assert resp.json()["status"] == "acknowledged" and resp.json()["acknowledgement_note"] == \
        "inspected"
    assert [line["alert_id"] for line in audited(caplog, "alert.acknowledged")] == [alert["id"]]
    assert client.post(url, headers=ADMIN).status_code == 409
    assert client.post(f"{BRIDGE}/alerts/{'0' * 32}/acknowledge", headers=ADMIN).status_code \
        == 404
    assert client.get(f"{BRIDGE}/alerts", params={"status": "open"}).json() == []
    post_all(client, passages[20:40])  # the bridge is still soft: a new alert opens
    assert len(client.get(f"{BRIDGE}/alerts", params={"status": "open"}).json()) >= 1
    assert len(client.get(f"{BRIDGE}/alerts", params={"status": "acknowledged"}).json()) == 1


@pytest.mark.parametrize(
    ("measured", "field"),
    [
        ({"max_midspan_displacement_m": -0.001}, "measured.max_midspan_displacement_m"),
        ({"max_midspan_displacement_m": 0.0}, "measured.max_midspan_displacement_m"),
        ({"max_midspan_displacement_m": 1e-300}, "measured.max_midspan_displacement_m"),
        ({"max_deck_acceleration_m_s2": "1.0"}, "measured.max_deck_acceleration_m_s2"),
        ({"max_deck_acceleration_m_s2": 5000.0}, "measured.max_deck_acceleration_m_s2"),
        ({"deck_strain": 1e-4}, "measured.deck_strain"),
        ({}, "measured"),
    ],
)
def test_bad_measured_values_are_422_naming_the_field_and_store_nothing(
    client: TestClient, measured: dict[str, Any], field: str
) -> None:
    good, _ = stream("e090-n200-seed402")
    bad = {**good[1], "measured": measured}
    for resp in (client.post("/v1/passages", json=bad),
                 client.post("/v1/passages/batch", json={"passages": [good[0], bad]})):
        assert resp.status_code == 422, resp.text
        assert field in resp.json()["detail"], resp.json()
    assert client.get("/v1/passages").json()["items"] == []
    state = client.get(f"{BRIDGE}/state").json()
    assert state["n_passages"] == 0 and state["drift_tests"] == []


def test_non_finite_measured_value_is_422(client: TestClient) -> None:
    body = ('{"bridge_id": "paper-23m", "speed_kmh": 300.0, '
            '"measured": {"max_midspan_displacement_m": NaN}}')
    resp = client.post("/v1/passages", content=body, headers={"content-type": "application/json"})
    assert resp.status_code == 422
    assert client.get("/v1/passages").json()["items"] == []


def test_answer_and_csv_carry_measured_residual_and_z(client: TestClient) -> None:
    passages, _ = stream("healthy-n200-seed401")
    answer = client.post("/v1/passages", json=passages[0]).json()
    disp = next(r for r in answer["responses"] if r["name"] == "max_midspan_displacement_m")
    measured = passages[0]["measured"]["max_midspan_displacement_m"]
    assert disp["measured"] == measured
    assert disp["residual"] == pytest.approx(measured - disp["value"], rel=1e-12)
    assert abs(disp["z"]) < 4 and answer["anomalies"] == [] and answer["monitored"]
    unmeasured = next(r for r in answer["responses"] if r["name"] == "max_wheel_unloading_rate")
    assert unmeasured["measured"] is None and unmeasured["z"] is None
    csv = client.get("/v1/passages", params={"format": "csv"}).text.splitlines()
    header = csv[0].split(",")
    row = dict(zip(header, csv[1].split(","), strict=True))
    assert float(row["max_midspan_displacement_m_measured"]) == measured
    assert float(row["max_midspan_displacement_m_z"]) == pytest.approx(disp["z"])


def test_a_passage_at_another_e_is_answered_but_not_monitored(client: TestClient) -> None:
    passages, _ = stream("healthy-n200-seed401")
    answer = client.post("/v1/passages", json={**passages[0], "elastic_modulus_pa": 3.0e10}).json()
    assert not answer["monitored"]
    assert client.get(f"{BRIDGE}/state").json()["n_passages"] == 0


def test_sensor_noise_is_part_of_the_bridge(client: TestClient) -> None:
    bridge = client.get(BRIDGE).json()
    assert bridge["sensor_noise"]["max_midspan_displacement_m"] == {"absolute": 1e-5,
                                                                     "relative": 0.02}
    patch = {"sensor_noise": {"max_deck_acceleration_m_s2": {"absolute": 0.05, "relative": 0.1}}}
    resp = client.patch(BRIDGE, json=patch, headers=ADMIN)
    assert resp.status_code == 200
    assert resp.json()["sensor_noise"]["max_deck_acceleration_m_s2"]["relative"] == 0.1
    assert resp.json()["sensor_noise"]["max_midspan_displacement_m"]["relative"] == 0.02
    bad = {"sensor_noise": {"max_deck_acceleration_m_s2": {"absolute": 0.05, "relative": 2.0}}}
    resp = client.patch(BRIDGE, json=bad, headers=ADMIN)
    assert resp.status_code == 422
    assert "sensor_noise.max_deck_acceleration_m_s2.relative" in resp.json()["detail"]


def test_a_measured_output_the_model_does_not_predict_is_422(
    tmp_path: Path, make_settings: Callable[..., Settings]
) -> None:
    models = tmp_path / "two-outputs"
    build_model(models, "paper-23m", "1", n_outputs=2)
    with TestClient(create_app(make_settings(models_dir=models))) as c:
        body = {"bridge_id": "paper-23m", "speed_kmh": 300.0,
                "measured": {"max_wheel_unloading_rate": 0.2}}
        resp = c.post("/v1/passages", json=body)
        assert resp.status_code == 422
        assert resp.json()["detail"].startswith("measured.max_wheel_unloading_rate: model")
        assert c.get("/v1/passages").json()["items"] == []
        ok = {**body, "measured": {"max_midspan_displacement_m": 0.001}}
        assert c.post("/v1/passages", json=ok).json()["monitored"]
        assert c.get(f"{BRIDGE}/state").json()["n_passages"] == 1


def test_the_state_history_ends_at_the_learnt_state_and_narrows(
    shipped: Callable[[], TestClient],
) -> None:
    """The dashboard's stiffness curve: E re-learnt from the first n stored passages; with all
    of them it equals the state the service accumulated passage by passage (sums in another
    order: 1e-9 relative), and its statistical part shrinks about as 1/sqrt(n) (from 10 to 120
    passages: sqrt(1/12) = 0.29; bound 0.6) while the model-error floor stays; more passages
    extend it."""
    from app.services.monitoring import state_history

    passages, meta = stream("e090-n200-seed402")
    with shipped() as client:
        post_all(client, passages[:120])
    client = shipped().__enter__()  # restarted: the epoch comes from the database
    state = client.get(f"{BRIDGE}/state").json()["elastic_modulus_pa"]
    history = state_history(client.app.state.runtime, "paper-23m")  # type: ignore[attr-defined]
    assert [n for n, _ in history] == [1, 2, 5, 10, 20, 50, 100, 120]
    last = history[-1][1]
    assert last.mean == pytest.approx(state["mean"], rel=1e-9)
    assert list(last.ci95) == pytest.approx(state["ci95"], rel=1e-9)
    assert last.statistical_std < 0.6 * history[3][1].statistical_std
    post_all(client, passages[120:130])  # extended with the passages stored since
    again = state_history(client.app.state.runtime, "paper-23m")  # type: ignore[attr-defined]
    assert [n for n, _ in again] == [1, 2, 5, 10, 20, 50, 100, 130]
    assert again[:7] == history[:7]
    assert again[-1][1].mean == pytest.approx(
        client.get(f"{BRIDGE}/state").json()["elastic_modulus_pa"]["mean"], rel=1e-9)
    client.__exit__(None, None, None)
