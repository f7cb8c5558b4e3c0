"""Request ids and JSON log lines: one line per request, the id on every line of it."""

from __future__ import annotations

import io
import json
import logging
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from app.observability import JsonFormatter, accepted_request_id, log_config
from tests.app.conftest import ADMIN

BODY = {"bridge_id": "paper-23m", "speed_kmh": 300.0}


@pytest.fixture
def log_lines() -> Iterator[io.StringIO]:
    """Everything logged under ``bridgesafe`` while the test runs, as JSON lines."""
    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    handler.setFormatter(JsonFormatter())
    logger = logging.getLogger("bridgesafe")
    previous = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield stream
    finally:
        logger.removeHandler(handler)
        logger.setLevel(previous)


def _lines(stream: io.StringIO) -> list[dict[str, object]]:
    return [json.loads(line) for line in stream.getvalue().splitlines()]


def test_one_json_line_per_request(client: TestClient, log_lines: io.StringIO) -> None:
    resp = client.post("/v1/passages", json=BODY, headers={"X-Request-ID": "trace-42"})
    assert resp.status_code == 201
    assert resp.headers["X-Request-ID"] == "trace-42"
    client.get("/v1/bridges/nope")
    lines = [line for line in _lines(log_lines) if line["logger"] == "bridgesafe.request"]
    assert len(lines) == 2
    first, second = lines
    assert first["method"] == "POST" and first["path"] == "/v1/passages"
    assert first["status"] == 201 and first["request_id"] == "trace-42"
    assert isinstance(first["duration_ms"], float) and first["duration_ms"] > 0
    assert first["client"] == "testclient:50000"
    assert first["level"] == "info" and str(first["ts"]).endswith("+00:00")
    assert second["status"] == 404 and second["path"] == "/v1/bridges/nope"
    assert len(str(second["request_id"])) == 32


def test_audit_line_carries_the_request_id(client: TestClient, log_lines: io.StringIO) -> None:
    resp = client.post("/admin/keys", json={"name": "station-1", "scopes": ["ingest"]},
                       headers={**ADMIN, "X-Request-ID": "admin-7"})
    assert resp.status_code == 201, resp.text
    audit = [line for line in _lines(log_lines) if line["logger"] == "bridgesafe.audit"]
    assert len(audit) == 1
    assert audit[0]["request_id"] == "admin-7"
    assert audit[0]["audit"]["event"] == "key.created"  # type: ignore[index]
    assert audit[0]["audit"]["name"] == "station-1"  # type: ignore[index]


@pytest.mark.parametrize("header", ["", "a b", "a" * 129, "tab\there", "é"])
def test_invalid_request_id_is_replaced(client: TestClient, header: str) -> None:
    resp = client.get("/health/live", headers={"X-Request-ID": header.encode("utf-8")})
    echoed = resp.headers["X-Request-ID"]
    assert echoed != header and len(echoed) == 32 and int(echoed, 16) >= 0


def test_generated_ids_differ_and_valid_ones_are_kept() -> None:
    assert accepted_request_id(None) != accepted_request_id(None)
    assert accepted_request_id("a" * 128) == "a" * 128
    assert accepted_request_id("~!/-_:") == "~!/-_:"


def test_log_config_writes_json_for_uvicorn_and_the_app() -> None:
    config = log_config()
    assert config["formatters"]["json"]["()"] is JsonFormatter
    assert config["loggers"]["uvicorn.access"]["propagate"] is False
    record = logging.LogRecord("x", logging.ERROR, __file__, 1, "boom %s", ("now",), None)
    assert json.loads(JsonFormatter().format(record))["message"] == "boom now"


def test_bridge_create_and_patch_are_audited(client: TestClient, log_lines: io.StringIO) -> None:
    new = {"id": "girder-24m", "name": "24 m", "span_m": 24.0, "elastic_modulus_pa": 3.4e10,
           "damping_ratio": 0.02}
    assert client.post("/v1/bridges", json=new,
                       headers={**ADMIN, "X-Request-ID": "c-1"}).status_code == 201
    assert client.patch("/v1/bridges/girder-24m", json={"damping_ratio": 0.025},
                        headers={**ADMIN, "X-Request-ID": "p-1"}).status_code == 200
    audit = [line for line in _lines(log_lines) if line["logger"] == "bridgesafe.audit"]
    assert [(a["audit"]["event"], a["request_id"]) for a in audit] == [  # type: ignore[index]
        ("bridge.created", "c-1"), ("bridge.updated", "p-1")]
    created, updated = (a["audit"] for a in audit)
    assert created["bridge_id"] == "girder-24m"  # type: ignore[index]
    assert created["fields"]["span_m"] == 24.0  # type: ignore[index]
    assert updated["changes"] == {"damping_ratio": 0.025}  # type: ignore[index]


def test_a_model_activation_is_audited(client: TestClient, log_lines: io.StringIO) -> None:
    resp = client.post("/v1/bridges/paper-23m/models/1/activate",
                       headers={**ADMIN, "X-Request-ID": "act-1"})
    assert resp.status_code == 200
    audit = [line for line in _lines(log_lines) if line["logger"] == "bridgesafe.audit"]
    assert [(a["audit"]["event"], a["request_id"]) for a in audit] == [  # type: ignore[index]
        ("model.activated", "act-1")]
    activated = audit[0]["audit"]
    assert activated["bridge_id"] == "paper-23m" and activated["version"] == "1"  # type: ignore[index]
    assert len(activated["sha256"]) == 64  # type: ignore[index,arg-type]
