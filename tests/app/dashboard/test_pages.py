"""Every dashboard page in a real headless Chromium against a real uvicorn: it loads with no
console error, no request leaves 127.0.0.1, a screenshot is taken (under tmp_path), and its
charts draw exactly the numbers the /v1 API answers for the same data (the plotted values are
in the SVG's data-* attributes; they are the API's JSON floats, so they compare equal)."""

from __future__ import annotations

import json
import math
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx

from app.settings import Settings
from tests.app.conftest import ADMIN, ADMIN_KEY
from tests.app.dashboard.conftest import EMPTY_BRIDGE, N_SEEDED, Seeded, screenshot
from tests.app.dashboard.harness import serve, watched_page

BRIDGE = "paper-23m"


def _api_passages(seeded: Seeded, bridge_id: str = BRIDGE) -> dict[str, dict[str, Any]]:
    """Every stored passage of the bridge by id (GET /v1/passages, newest 1000)."""
    answer = seeded.api.get("/v1/passages", params={"bridge_id": bridge_id, "order": "desc",
                                                     "limit": 1000})
    answer.raise_for_status()
    return {p["id"]: p for p in answer.json()["items"]}


def _response(passage: dict[str, Any], name: str) -> dict[str, Any]:
    return next(r for r in passage["responses"] if r["name"] == name)


def _series(page: Any, chart: str) -> dict[str, dict[str, Any]]:
    """The ``g.series`` of a chart: name -> its dataset with values parsed."""
    found = page.eval_on_selector_all(
        f'svg[data-chart="{chart}"] g.series',
        "els => els.map(e => Object.assign({}, e.dataset))")
    return {s.get("criterion") or s["series"]: {
        **s, "values": json.loads(s["values"]), "xs": json.loads(s.get("xs", "null"))}
        for s in found}


def _bars(page: Any, chart: str) -> list[dict[str, Any]]:
    return list(page.eval_on_selector_all(
        f'svg[data-chart="{chart}"] rect.bar', "els => els.map(e => Object.assign({}, "
        "e.dataset))"))


def test_fleet_page(seeded: Seeded, context: Any, tmp_path: Path) -> None:
    page, visit = watched_page(context)
    page.goto(f"{seeded.base}/dashboard", wait_until="load")
    visit.check()
    screenshot(page, tmp_path, "fleet")
    passages = _api_passages(seeded).values()
    worst = max(p["max_utilisation"] for p in passages)
    bars = {b["bridge"]: b for b in _bars(page, "fleet-worst")}
    assert float(bars[BRIDGE]["value"]) == worst  # the API's float, unchanged
    assert bars[EMPTY_BRIDGE]["value"] == "null"  # no passage: no bar, no failure
    row = page.locator(f'tr[data-bridge="{EMPTY_BRIDGE}"]')
    assert "no active model" in row.inner_text()
    bridge = seeded.api.get(f"/v1/bridges/{BRIDGE}").json()
    text = page.locator(f'tr[data-bridge="{BRIDGE}"]').inner_text()
    assert f"{bridge['elastic_modulus_pa'] / 1e9:.4g} GPa" in text
    assert f"{N_SEEDED} passages" in text  # the 24 h window and the last 1000 hold them all


def test_bridge_page_charts_are_the_api_numbers(seeded: Seeded, context: Any,
                                                tmp_path: Path) -> None:
    page, visit = watched_page(context)
    page.goto(f"{seeded.base}/dashboard/bridges/{BRIDGE}", wait_until="load")
    # the reliability section computes for seconds: ask the API the same meanwhile
    request = json.loads(page.inner_text("code[data-reliability-request]"))
    with ThreadPoolExecutor(2) as pool:
        reliability = pool.submit(seeded.api.post, "/v1/reliability", json=request)
        speed_limits = pool.submit(seeded.api.get, f"/v1/bridges/{BRIDGE}/speed-limits",
                                   params={"passages_per_year": request["passages_per_year"]})
        _check_passage_charts(seeded, page)
        page.wait_for_selector("#reliability[data-state=ready]", timeout=120_000)
        _check_reliability(page, reliability.result().json(), speed_limits.result().json())
    visit.check()
    screenshot(page, tmp_path, "bridge")


def _check_passage_charts(seeded: Seeded, page: Any) -> None:
    """Utilisation over time, measured against predicted, drift and stiffness charts."""
    api = _api_passages(seeded)
    ids = page.get_attribute('svg[data-chart="utilisation"]', "data-passage-ids").split(",")
    assert sorted(ids) == sorted(api)
    series = _series(page, "utilisation")
    assert series, "no utilisation line drawn"
    for criterion, s in series.items():
        assert s["values"] == [_response(api[i], criterion)["utilisation"] for i in ids]
    measured = _series(page, "measured-max_midspan_displacement_m")
    measured_ids = measured["measured"]["passageIds"].split(",")
    assert len(measured_ids) == N_SEEDED // 2
    assert measured["measured"]["values"] == [
        _response(api[i], "max_midspan_displacement_m")["measured"] for i in measured_ids]
    assert measured["predicted"]["values"] == [
        _response(api[i], "max_midspan_displacement_m")["value"] for i in measured_ids]
    state = seeded.api.get(f"/v1/bridges/{BRIDGE}/state").json()
    drift = {(b["output"], b["side"]): float(b["value"]) for b in _bars(page, "drift")}
    for test in state["drift_tests"]:
        assert drift[(test["output"], "S+")] == test["upper"]
        assert drift[(test["output"], "S-")] == test["lower"]
    now = page.eval_on_selector('svg[data-chart="stiffness"] g.estimate[data-label="now"]',
                                "e => Object.assign({}, e.dataset)")
    assert float(now["mean"]) == state["elastic_modulus_pa"]["mean"] * 1e-9
    assert float(now["x"]) == state["n_passages"] == N_SEEDED // 2
    learnt = page.eval_on_selector_all('svg[data-chart="stiffness"] g.estimate[data-label=""]',
                                       "es => es.map(e => Number(e.dataset.x))")
    assert len(learnt) >= 5 and learnt == sorted(learnt) and learnt[-1] < float(now["x"]), (
        "the estimate from the first n passages, as the state narrowed")


def _check_reliability(page: Any, reliability: dict[str, Any], speeds: dict[str, Any]) -> None:
    """One-year beta bars and the speed curve against POST /v1/reliability and GET
    /v1/bridges/{id}/speed-limits."""
    periods = {c["criterion"]: c["period"] for c in reliability["results"]}
    bars = _bars(page, "reliability")
    assert {b["criterion"] for b in bars} == set(periods)
    for b in bars:
        period = periods[b["criterion"]]
        assert json.loads(b["value"]) == period["reliability_index"]  # null: P of 0 or 1
        target = period["target_reliability_index"]
        assert b["target"] == ("null" if target is None else repr(target))
    curves = _series(page, "speed-curve")
    for c in speeds["criteria"]:
        assert curves[c["criterion"]]["values"] == c["reliability_index"]
        assert curves[c["criterion"]]["xs"] == speeds["speeds_kmh"]
    limit = page.get_attribute("[data-speed-limit]", "data-speed-limit")
    expected = speeds["speed_limit_kmh"]
    assert (limit == "null") if expected is None else float(limit) == expected


def test_bridge_page_without_model_says_what_is_missing(seeded: Seeded, context: Any,
                                                        tmp_path: Path) -> None:
    page, visit = watched_page(context)
    page.goto(f"{seeded.base}/dashboard/bridges/{EMPTY_BRIDGE}", wait_until="load")
    page.wait_for_selector("body[data-ready=all]", timeout=60_000)
    visit.check()
    screenshot(page, tmp_path, "bridge-empty")
    text = page.inner_text("main")
    for said in ("No passage with a utilisation", "No measured response",
                 "No learnt state", "No reliability", "No active model for this bridge"):
        assert said in text
    assert page.locator("svg.chart").count() == 0


def test_passage_page(seeded: Seeded, context: Any, tmp_path: Path) -> None:
    api = _api_passages(seeded)
    worst = max(api.values(), key=lambda p: p["max_utilisation"])
    page, visit = watched_page(context)
    page.goto(f"{seeded.base}/dashboard/passages/{worst['id']}", wait_until="load")
    visit.check()
    screenshot(page, tmp_path, "passage")
    bars = {b["criterion"]: float(b["value"]) for b in _bars(page, "passage-utilisation")}
    stored = seeded.api.get(f"/v1/passages/{worst['id']}").json()
    assert bars == {r["name"]: r["utilisation"] for r in stored["responses"]
                    if r["utilisation"] is not None}
    assert page.get_attribute("[data-governing]", "data-governing") == \
        stored["governing_criterion"]
    assert max(bars, key=bars.__getitem__) == stored["governing_criterion"]
    for name, value in stored["inputs"].items():
        assert name in page.inner_text("main") and math.isfinite(value)


def test_models_page_follows_a_retrain_job_live(seeded: Seeded, context: Any,
                                                tmp_path: Path) -> None:
    job = f"/admin/jobs/{seeded.job_id}"
    deadline = time.monotonic() + 120
    while seeded.api.get(job, headers=ADMIN).json()["progress"] <= 0:  # the worker reports
        assert time.monotonic() < deadline, "the retrain job never reported progress"
        time.sleep(0.1)
    page, visit = watched_page(context)
    page.goto(f"{seeded.base}/dashboard/models", wait_until="load")
    row = f'tr[data-job="{seeded.job_id}"]'
    assert page.get_attribute("#jobs", "data-polling") == "yes"  # rendered while active
    assert page.get_attribute(f"{row} .job-status", "data-status") == "running"
    shown = page.eval_on_selector(f"{row} progress", "e => e.value")
    # without a reload, the page follows the job: its progress grows, then its cancellation
    page.wait_for_function(f"() => document.querySelector('{row} progress').value > {shown}",
                           timeout=30_000)
    seeded.api.post(f"{job}/cancel", headers=ADMIN).raise_for_status()
    page.wait_for_selector(f'{row} .job-status[data-status="cancelled"]', timeout=30_000)
    page.wait_for_selector('#jobs[data-polling="done"]', timeout=30_000)
    visit.check()
    screenshot(page, tmp_path, "models")
    listed = seeded.api.get(f"/v1/bridges/{BRIDGE}/models").json()
    bars = _bars(page, "model-skill")
    assert {b["version"] for b in bars} == {m["version"] for m in listed} == {"1", "2"}
    for model in listed:
        card = seeded.api.get(f"/v1/bridges/{BRIDGE}/models/{model['version']}").json()["card"]
        skill = {o["name"]: o["metrics"]["skill"] for o in card["outputs"]}
        assert {b["output"]: float(b["value"]) for b in bars
                if b["version"] == model["version"]} == skill
    active = next(m["version"] for m in listed if m["active"])
    assert f"v{active} (active)" in page.inner_text("table.versions th.active")


def test_exceedance_form(seeded: Seeded, context: Any, tmp_path: Path) -> None:
    page, visit = watched_page(context)
    page.goto(f"{seeded.base}/dashboard/query", wait_until="load")
    page.select_option("select[name=bridge_id]", BRIDGE)
    page.select_option("select[name=response]", "max_deck_acceleration_m_s2")
    page.fill("input[name=n_samples]", "20000")
    page.fill("input[name=seed]", "3")
    page.fill("input[name=limit]", "1.5")
    page.click("form.query button[type=submit]")
    page.wait_for_selector("#answer", timeout=60_000)
    visit.check()
    screenshot(page, tmp_path, "query")
    request = json.loads(page.get_attribute("#answer", "data-request"))
    assert request["n_samples"] == 20000 and request["limit"] == 1.5
    answer = seeded.api.post("/v1/exceedance", json=request).json()
    chart = 'svg[data-chart="exceedance"]'
    assert json.loads(page.get_attribute(chart, "data-counts")) == answer["histogram"]["counts"]
    assert json.loads(page.get_attribute(chart, "data-edges")) == answer["histogram"]["edges"]
    assert float(page.get_attribute(chart, "data-limit")) == answer["limit"] == 1.5
    assert float(page.get_attribute("[data-probability]", "data-probability")) == \
        answer["probability"]


def test_a_request_to_another_host_is_seen_and_refused(seeded: Seeded, context: Any) -> None:
    """The guard of the other tests works: a fetch to another host is recorded, never sent."""
    page, visit = watched_page(context)
    page.goto("about:blank")  # no dashboard CSP, which would block the fetch itself
    page.evaluate("fetch('http://192.0.2.1/x').catch(() => null)")
    page.wait_for_timeout(200)
    assert visit.refused == ["http://192.0.2.1/x"]


def test_login_keeps_the_key_out_of_reach_of_scripts_and_pages(
        seeded: Seeded, context: Any, tmp_path: Path) -> None:
    """With REQUIRE_API_KEYS the browser is sent to the login form, then back with a cookie
    no script can read; no page shows the key."""
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'keys.db'}",  # type: ignore[call-arg]
                        models_dir=seeded.models, retrained_models_dir=tmp_path / "retrained",
                        admin_api_key=ADMIN_KEY, require_api_keys=True)
    with serve(settings) as base:
        key = httpx.post(f"{base}/admin/keys", headers=ADMIN, timeout=30,
                         json={"name": "control-room", "scopes": ["read"]}).json()["key"]
        page, visit = watched_page(context)
        page.goto(f"{base}/dashboard/models", wait_until="load")
        assert "/dashboard/login?next=" in page.url
        page.fill("input[name=key]", key)
        page.click("form.login button[type=submit]")
        page.wait_for_url(f"{base}/dashboard/models")
        assert page.evaluate("document.cookie") == ""  # HttpOnly
        assert key not in page.content()
        (cookie,) = context.cookies(f"{base}/dashboard")
        assert (cookie["httpOnly"], cookie["sameSite"], cookie["path"]) == (
            True, "Strict", "/dashboard")
        page.goto(f"{base}/dashboard", wait_until="load")
        assert key not in page.content() and "Fleet" in page.inner_text("h1")
        visit.check()
