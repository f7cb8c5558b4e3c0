"""Domain errors and the handlers that render every error as an RFC 9457 problem.

Services raise :class:`DomainError` subclasses and never ``HTTPException``; the handlers
below are the only place that maps errors to HTTP status codes. Every non-2xx answer is
``application/problem+json``::

    {"type": "https://bridgesafe.example/problems/not_found", "title": "Resource not found",
     "status": 404, "detail": "bridge 'x' not found", "instance": "/v1/bridges/x",
     "error": "not_found", "request_id": "..."}

``type`` is :data:`PROBLEM_TYPE_BASE` plus the machine code ``error`` (kept as an extension
member, clients read it); ``instance`` is the request path; validation problems add
``fields: [{"field", "message"}]``; ``request_id`` is the request's ``X-Request-ID``.
:class:`UnhandledErrors` answers any other exception with a 500 problem and keeps the
connection usable.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from http import HTTPStatus
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.observability import current_request_id

log = logging.getLogger(__name__)

#: Media type of every error answer (RFC 9457).
PROBLEM_MEDIA_TYPE = "application/problem+json"
#: ``type`` of a problem is this base plus its ``error`` code (an identifier, not a page).
PROBLEM_TYPE_BASE = "https://bridgesafe.example/problems/"

#: ``title`` per ``error`` code: the same for every occurrence of the problem type.
TITLES: dict[str, str] = {
    "bad_request": "Bad request",
    "validation_error": "Invalid request",
    "out_of_domain": "Input outside the model's validated domain",
    "invalid_model": "Invalid model artifact",
    "not_found": "Resource not found",
    "method_not_allowed": "Method not allowed",
    "conflict": "Conflict with the stored state",
    "no_active_model": "No active model for the bridge",
    "unauthorized": "Missing, wrong or revoked API key",
    "forbidden": "API key lacks the required scope",
    "admin_disabled": "Admin routes disabled",
    "unavailable": "Service not ready",
    "payload_too_large": "Request body too large",
    "internal_error": "Unexpected server error",
}


class DomainError(Exception):
    """Base of every error the service reports to clients.

    ``fields`` maps each culprit request field to its message, which names the field as
    validation messages do (``"n_samples: 3000000 above the allowed maximum 2000000"``); it is
    rendered as the problem's ``fields``.
    """

    status_code = 400
    error = "bad_request"

    def __init__(self, detail: str, fields: Mapping[str, str] | None = None) -> None:
        super().__init__(detail)
        self.detail = detail
        self.fields = dict(fields) if fields is not None else None


class NotFound(DomainError):
    """A referenced resource does not exist."""

    status_code = 404
    error = "not_found"


class Conflict(DomainError):
    """The request conflicts with the stored state (idempotency key, running job, ...)."""

    status_code = 409
    error = "conflict"


class NoActiveModel(Conflict):
    """The bridge exists but has no loaded model (register or activate one)."""

    error = "no_active_model"


class InvalidInput(DomainError):
    """Semantically invalid input that the schema alone cannot catch."""

    status_code = 422
    error = "validation_error"


class OutOfDomain(InvalidInput):
    """An input lies outside the surrogate's training range and strict mode was requested."""

    error = "out_of_domain"


class InvalidModel(DomainError):
    """A model artifact is malformed or its sha256 does not match its card."""

    status_code = 422
    error = "invalid_model"


class Unauthorized(DomainError):
    """Missing, wrong or revoked API key."""

    status_code = 401
    error = "unauthorized"


class Forbidden(DomainError):
    """A valid API key without the scope the route needs."""

    status_code = 403
    error = "forbidden"


class AdminDisabled(DomainError):
    """No admin key configured: admin routes are disabled."""

    status_code = 503
    error = "admin_disabled"


class ServiceUnavailable(DomainError):
    """A dependency (model, database) is not ready."""

    status_code = 503
    error = "unavailable"


def problem(
    status: int,
    error: str,
    detail: str,
    instance: str,
    fields: list[dict[str, str]] | None = None,
) -> dict[str, Any]:
    """The RFC 9457 body of every non-2xx answer (``fields`` only when given)."""
    body: dict[str, Any] = {
        "type": PROBLEM_TYPE_BASE + error,
        "title": TITLES.get(error) or HTTPStatus(status).phrase,
        "status": status,
        "detail": detail,
        "instance": instance,
        "error": error,
    }
    if fields is not None:
        body["fields"] = fields
    request_id = current_request_id()
    if request_id is not None:
        body["request_id"] = request_id
    return body


class ProblemResponse(JSONResponse):
    """A JSON response with the problem media type."""

    media_type = PROBLEM_MEDIA_TYPE


async def send_problem(
    send: Send, scope: Scope, status: int, error: str, detail: str,
    headers: list[tuple[bytes, bytes]] | None = None,
) -> None:
    """Send a complete problem answer from pure ASGI code (middleware)."""
    instance = scope.get("root_path", "") + scope.get("path", "")
    body = json.dumps(problem(status, error, detail, instance), separators=(",", ":")).encode()
    await send({
        "type": "http.response.start",
        "status": status,
        "headers": [
            (b"content-type", PROBLEM_MEDIA_TYPE.encode()),
            (b"content-length", str(len(body)).encode()),
            *(headers or []),
        ],
    })
    await send({"type": "http.response.body", "body": body})


def _field_name(loc: tuple[Any, ...]) -> str:
    parts = [str(p) for p in loc if p not in ("body",)]
    return ".".join(parts) if parts else "body"


def _describe(err: Mapping[str, Any]) -> tuple[str, str]:
    """``(field, "field: message")``; pydantic's messages state the violated bound or the
    allowed values. A body that is no JSON is the field ``body``, its message the JSON error
    and its character position (not the position as a field name)."""
    loc = tuple(err.get("loc", ()))
    if err.get("type") == "json_invalid":
        position = loc[1] if len(loc) > 1 else 0
        reason = (err.get("ctx") or {}).get("error", "invalid JSON")
        return "body", f"body: invalid JSON at character {position}: {reason}"
    field = _field_name(loc)
    return field, f"{field}: {err.get('msg', 'invalid value')}"


def _fields(pairs: list[tuple[str, str]]) -> list[dict[str, str]]:
    return [{"field": field, "message": message} for field, message in pairs]


def _detail(pairs: list[tuple[str, str]]) -> str:
    return "; ".join(message for _, message in pairs[:5]) or "invalid request"


async def _domain_handler(request: Request, exc: Exception) -> ProblemResponse:
    assert isinstance(exc, DomainError)
    fields = _fields(list(exc.fields.items())) if exc.fields is not None else None
    body = problem(exc.status_code, exc.error, exc.detail, request.url.path, fields)
    return ProblemResponse(body, status_code=exc.status_code)


async def _validation_handler(request: Request, exc: Exception) -> ProblemResponse:
    assert isinstance(exc, RequestValidationError)
    pairs = [_describe(e) for e in exc.errors()]
    body = problem(422, "validation_error", _detail(pairs), request.url.path, _fields(pairs))
    return ProblemResponse(body, status_code=422)


_HTTP_ERRORS = {404: "not_found", 405: "method_not_allowed", 413: "payload_too_large"}


async def _http_handler(request: Request, exc: Exception) -> ProblemResponse:
    assert isinstance(exc, StarletteHTTPException)
    if exc.status_code == 400 and isinstance(exc.__cause__, UnicodeDecodeError):
        # FastAPI's 400 "error parsing the body": a body that is no UTF-8 is no JSON either
        bad = exc.__cause__
        message = (f"body: invalid JSON: byte {bad.object[bad.start]:#04x} at position "
                   f"{bad.start} is not UTF-8")
        body = problem(422, "validation_error", message, request.url.path,
                       _fields([("body", message)]))
        return ProblemResponse(body, status_code=422)
    error = _HTTP_ERRORS.get(exc.status_code, "bad_request" if exc.status_code < 500 else
                             "internal_error")
    body = problem(exc.status_code, error, str(exc.detail), request.url.path)
    return ProblemResponse(body, status_code=exc.status_code, headers=exc.headers)


class UnhandledErrors:
    """Pure ASGI middleware: an exception no handler took becomes a logged 500 problem.

    Nothing is re-raised, so the server keeps the keep-alive connection usable. When the
    answer had already started (a streaming CSV) no complete response can follow: the
    response is left unfinished, and the server closes the connection, so the client sees a
    truncated body rather than a silently short one.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def tracking_send(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, receive, tracking_send)
        except Exception:
            log.exception("unhandled error in %s %s", scope["method"], scope["path"])
            if not started:
                await send_problem(send, scope, 500, "internal_error",
                                   "unexpected server error; it has been logged")


def install_error_handlers(app: FastAPI) -> None:
    """Register the handlers that render every error as a problem (``UnhandledErrors``,
    installed as middleware, takes the rest)."""
    app.add_exception_handler(DomainError, _domain_handler)
    app.add_exception_handler(RequestValidationError, _validation_handler)
    app.add_exception_handler(StarletteHTTPException, _http_handler)
