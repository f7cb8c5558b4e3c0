"""Errors as RFC 9457 problems: shape, malformed JSON, unknown query parameters, streamed
bodies above the cap, OpenAPI error documentation, and 500s on a real uvicorn."""

from __future__ import annotations

import http.client
import threading
import time
from collections.abc import Callable, Iterator
from typing import Annotated

import pytest
import uvicorn
from fastapi import Depends, FastAPI, Query
from fastapi.responses import StreamingResponse
from fastapi.testclient import TestClient

from app.errors import PROBLEM_MEDIA_TYPE, PROBLEM_TYPE_BASE
from app.main import create_app
from app.settings import Settings
from tests.app.test_e2e_uvicorn import free_port

PROBLEM_MEMBERS = {"type", "title", "status", "detail", "instance", "error"}


def assert_problem(resp: object, status: int, error: str, instance: str) -> dict[str, object]:
    """The response is a problem of ``status`` and ``error`` about ``instance``."""
    assert resp.status_code == status, resp.text  # type: ignore[attr-defined]
    assert resp.headers["content-type"] == PROBLEM_MEDIA_TYPE  # type: ignore[attr-defined]
    body: dict[str, object] = resp.json()  # type: ignore[attr-defined]
    assert PROBLEM_MEMBERS <= body.keys(), body
    assert body["type"] == PROBLEM_TYPE_BASE + error
    assert body["status"] == status and body["error"] == error
    assert body["instance"] == instance
    assert isinstance(body["title"], str) and body["title"]
    return body


def test_errors_are_problem_documents_with_the_request_id(client: TestClient) -> None:
    resp = client.get("/v1/bridges/nowhere", headers={"X-Request-ID": "req-1"})
    body = assert_problem(resp, 404, "not_found", "/v1/bridges/nowhere")
    assert body["title"] == "Resource not found"
    assert body["detail"] == "bridge 'nowhere' not found"
    assert body["request_id"] == "req-1"
    assert "fields" not in body


def test_validation_problem_lists_the_fields(client: TestClient) -> None:
    resp = client.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": -1})
    body = assert_problem(resp, 422, "validation_error", "/v1/passages")
    assert [f["field"] for f in body["fields"]] == ["speed_kmh"]  # type: ignore[index,union-attr]
    assert "speed_kmh" in str(body["detail"])


def test_malformed_json_names_the_body_and_the_position(client: TestClient) -> None:
    raw = b'{"bridge_id": "paper-23m", "speed_kmh": 30,, }'
    resp = client.post("/v1/passages", content=raw,
                       headers={"content-type": "application/json"})
    body = assert_problem(resp, 422, "validation_error", "/v1/passages")
    (field,) = body["fields"]  # type: ignore[misc]
    assert field["field"] == "body"
    assert field["message"].startswith("body: invalid JSON at character 43: ")
    assert "double quotes" in field["message"]
    resp = client.post("/v1/passages", content=b'{"bridge_id": "\xff"}',
                       headers={"content-type": "application/json"})
    body = assert_problem(resp, 422, "validation_error", "/v1/passages")
    assert body["fields"] == [{"field": "body", "message": "body: invalid JSON: byte 0xff at "
                                                           "position 15 is not UTF-8"}]


def test_unknown_query_parameter_is_refused_with_the_accepted_ones(client: TestClient) -> None:
    resp = client.get("/v1/passages", params={"bridge": "nope"})
    body = assert_problem(resp, 422, "validation_error", "/v1/passages")
    (field,) = body["fields"]  # type: ignore[misc]
    assert field["field"] == "query.bridge"
    assert field["message"].startswith("query.bridge: unknown query parameter; accepted: ")
    accepted = set(field["message"].split("accepted: ", 1)[1].split(", "))
    assert {"bridge_id", "cursor", "limit", "since", "until", "verdict"} <= accepted
    assert client.get("/v1/passages", params={"bridge_id": "nope"}).json()["items"] == []
    resp = client.get("/health/live", params={"verbose": "1"})
    body = assert_problem(resp, 422, "validation_error", "/health/live")
    assert body["detail"] == "query.verbose: unknown query parameter; accepted: none"


def paging(page: Annotated[int, Query(ge=1)] = 1) -> int:
    """A dependency declaring a query parameter."""
    return page


def test_query_parameters_of_sub_dependencies_are_accepted(
    make_settings: Callable[..., Settings],
) -> None:
    app = create_app(make_settings())

    @app.get("/probe")
    def probe(page: Annotated[int, Depends(paging)], q: str = "") -> dict[str, object]:
        return {"page": page, "q": q}

    with TestClient(app) as c:
        assert c.get("/probe", params={"page": 2, "q": "x"}).json() == {"page": 2, "q": "x"}
        body = c.get("/probe", params={"pages": 2}).json()
    assert body["fields"] == [{"field": "query.pages",
                               "message": "query.pages: unknown query parameter; accepted: "
                                          "page, q"}]


def test_streamed_body_above_the_cap_is_413(make_settings: Callable[..., Settings]) -> None:
    def chunks() -> Iterator[bytes]:  # no Content-Length: sent chunked
        yield b'{"bridge_id": "paper-23m", "speed_kmh": 300, "pad": "'
        for _ in range(10):
            yield b" " * 500
        yield b'"}'

    with TestClient(create_app(make_settings(max_body_bytes=2048))) as c:
        resp = c.post("/v1/passages", content=chunks(),
                      headers={"content-type": "application/json"})
    body = assert_problem(resp, 413, "payload_too_large", "/v1/passages")
    assert body["detail"] == "request body above the allowed 2048 bytes"


def test_openapi_lists_only_each_routes_problems(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    problem_ref = {"$ref": "#/components/schemas/Problem"}
    for path, operations in spec["paths"].items():
        for method, operation in operations.items():
            errors = {code: r for code, r in operation["responses"].items() if code[0] in "45"}
            assert {"422", "500"} <= errors.keys(), (method, path)
            for code, response in errors.items():
                assert response["content"] == {PROBLEM_MEDIA_TYPE: {"schema": problem_ref}}, (
                    method, path, code)
    assert set(spec["paths"]["/health/live"]["get"]["responses"]) == {"200", "422", "500"}
    assert "409" in spec["paths"]["/v1/bridges"]["post"]["responses"]
    assert "409" not in spec["paths"]["/v1/bridges/{bridge_id}"]["get"]["responses"]
    schemas = spec["components"]["schemas"]
    assert "HTTPValidationError" not in schemas
    assert set(schemas["Problem"]["required"]) == PROBLEM_MEMBERS


@pytest.fixture
def live_server(make_settings: Callable[..., Settings]) -> Iterator[tuple[FastAPI, int]]:
    """The app on a real uvicorn in this process, with two routes that raise."""
    app = create_app(make_settings())

    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError("boom")

    @app.get("/boom-stream")
    def boom_stream() -> StreamingResponse:
        def rows() -> Iterator[bytes]:
            yield b"a,b\n"
            raise RuntimeError("boom in the stream")

        return StreamingResponse(rows(), media_type="text/csv")

    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port,
                                           log_level="warning", lifespan="on"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive(), "uvicorn did not start"
        time.sleep(0.05)
    yield app, port
    server.should_exit = True
    thread.join(timeout=30)


def test_unhandled_error_is_a_500_problem_and_the_connection_stays_usable(
    live_server: tuple[FastAPI, int], caplog: pytest.LogCaptureFixture,
) -> None:
    _, port = live_server
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", "/boom")
    resp = conn.getresponse()
    raw = resp.read()
    assert resp.status == 500 and resp.getheader("connection") != "close"
    conn.request("GET", "/health/live")  # the same keep-alive connection
    again = conn.getresponse()
    assert again.status == 200 and again.read() == b'{"status":"live"}'
    conn.close()
    assert resp.getheader("content-type") == PROBLEM_MEDIA_TYPE
    assert b'"error":"internal_error"' in raw and b'"instance":"/boom"' in raw
    assert b"boom" not in raw.replace(b"/boom", b"")  # no exception text leaks
    assert any(r.exc_info and "boom" in str(r.exc_info[1]) for r in caplog.records)


def test_error_inside_a_started_stream_closes_the_connection(
    live_server: tuple[FastAPI, int],
) -> None:
    _, port = live_server
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", "/boom-stream")
    resp = conn.getresponse()
    assert resp.status == 200
    with pytest.raises(http.client.IncompleteRead):  # truncated, never silently short
        resp.read()
    conn.close()
    fresh = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    fresh.request("GET", "/health/live")
    assert fresh.getresponse().status == 200
    fresh.close()
