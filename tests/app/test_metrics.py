"""GET /metrics: the Prometheus text format after real requests, parsed back."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families
from sqlalchemy import create_engine

from app.main import create_app
from app.orm import JobRow
from app.settings import Settings

BODY = {"bridge_id": "paper-23m", "speed_kmh": 300.0}


def _samples(client: TestClient) -> dict[str, list[tuple[dict[str, str], float]]]:
    resp = client.get("/metrics")
    assert resp.status_code == 200, resp.text
    assert resp.headers["content-type"].startswith("text/plain")
    out: dict[str, list[tuple[dict[str, str], float]]] = {}
    for family in text_string_to_metric_families(resp.text):
        for sample in family.samples:
            out.setdefault(sample.name, []).append((sample.labels, sample.value))
    return out


def _value(samples: list[tuple[dict[str, str], float]], **labels: str) -> float:
    return sum(v for lab, v in samples if all(lab.get(k) == x for k, x in labels.items()))


def test_metrics_after_real_requests(client: TestClient) -> None:
    verdicts = [client.post("/v1/passages", json=BODY).json()["verdict"] for _ in range(3)]
    client.post("/v1/passages", json={**BODY, "speed_kmh": 1000.0})  # 422
    client.get("/v1/bridges/paper-23m")
    client.get("/v1/bridges/nope")  # 404, same route template
    client.get("/no/such/route")
    got = _samples(client)

    latency = got["bridgesafe_http_request_duration_seconds_count"]
    assert _value(latency, route="/v1/passages", method="POST", status="2xx") == 3
    assert _value(latency, route="/v1/passages", method="POST", status="4xx") == 1
    assert _value(latency, route="/v1/bridges/{bridge_id}", method="GET", status="2xx") == 1
    assert _value(latency, route="/v1/bridges/{bridge_id}", method="GET", status="4xx") == 1
    assert _value(latency, route="<unmatched>", status="4xx") == 1
    assert not any("nope" in lab["route"] for lab, _ in latency), "raw paths are no labels"
    buckets = got["bridgesafe_http_request_duration_seconds_bucket"]
    assert _value(buckets, route="/v1/passages", method="POST", status="2xx", le="+Inf") == 3

    passages = got["bridgesafe_passages_total"]
    for verdict in set(verdicts):
        assert _value(passages, bridge="paper-23m", verdict=verdict) == verdicts.count(verdict)
    commits = got["bridgesafe_writer_commit_duration_seconds_count"]
    assert 1 <= _value(commits, outcome="ok") <= 3
    assert got["bridgesafe_writer_queue_depth"] == [({}, 0.0)]

    assert got["bridgesafe_database_up"] == [({}, 1.0)]
    assert got["bridgesafe_active_model_info"] == [({"bridge": "paper-23m", "version": "1"}, 1.0)]
    jobs = dict((lab["state"], v) for lab, v in got["bridgesafe_retrain_jobs"])
    assert jobs == {s: 0.0 for s in
                    ("queued", "running", "succeeded", "rejected", "failed", "cancelled")}


def test_job_states_are_read_from_the_database_at_scrape_time(client: TestClient) -> None:
    rt = client.app.state.runtime  # type: ignore[attr-defined]
    with rt.sessions() as session:
        for i, status in enumerate(["failed", "failed", "succeeded"]):
            session.add(JobRow(id=f"job{i}", bridge_id="paper-23m", status=status, params={},
                               version=str(10 + i)))
        session.commit()
    jobs = dict((lab["state"], v) for lab, v in _samples(client)["bridgesafe_retrain_jobs"])
    assert jobs["failed"] == 2 and jobs["succeeded"] == 1 and jobs["running"] == 0


def test_scrape_answers_when_the_database_cannot_be_read(client: TestClient,
                                                         tmp_path: Path) -> None:
    unreachable = create_engine(f"sqlite:///{tmp_path / 'no' / 'such' / 'dir' / 'x.db'}")
    client.app.state.metrics.database.engine = unreachable  # type: ignore[attr-defined]
    got = _samples(client)
    assert got["bridgesafe_database_up"] == [({}, 0.0)]
    assert "bridgesafe_retrain_jobs" not in got and "bridgesafe_active_model_info" not in got


def test_every_app_has_its_own_registry(make_settings: Callable[..., Settings]) -> None:
    with TestClient(create_app(make_settings())) as first:
        first.post("/v1/passages", json=BODY)
    with TestClient(create_app(make_settings())) as second:
        got = _samples(second)
    assert "bridgesafe_passages_total" not in got or all(
        v == 0 for _, v in got["bridgesafe_passages_total"]
    )
    assert _value(got.get("bridgesafe_http_request_duration_seconds_count", []),
                  route="/v1/passages") == 0


def _in_process(code: str, metrics_dir: Path) -> str:
    env = {**os.environ, "PROMETHEUS_MULTIPROC_DIR": str(metrics_dir)}
    run = subprocess.run([sys.executable, "-c", "from app.metrics import AppMetrics\n" + code],
                         env=env, capture_output=True, text=True, timeout=60, check=True)
    return run.stdout


def test_multiprocess_mode_sums_the_workers(tmp_path: Path) -> None:
    """Two worker processes record into PROMETHEUS_MULTIPROC_DIR; a third one's scrape sums
    them, and a stopped worker's queue depth is dropped."""
    row = "{'bridge_id': 'b1', 'verdict': 'pass'}"
    _in_process(f"m = AppMetrics(); m.writer.committed(0.01, [{row}] * 3)\n"
                "m.writer.queued(); m.writer.queued(); m.process_stopped()", tmp_path)
    _in_process(f"m = AppMetrics(); m.writer.committed(0.02, [{row}] * 4); m.writer.queued()",
                tmp_path)
    text = _in_process("import sys; sys.stdout.write(AppMetrics().exposition().decode())",
                       tmp_path)
    got = {s.name: s for f in text_string_to_metric_families(text) for s in f.samples
           if not s.name.endswith("_created")}
    assert got["bridgesafe_passages_total"].value == 7
    assert got["bridgesafe_writer_commit_duration_seconds_count"].value == 2
    # the second process exited without process_stopped(): its file stays and counts (1)
    assert got["bridgesafe_writer_queue_depth"].value == 1
