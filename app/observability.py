"""Request ids and JSON logs: one line per request, every line carrying its request's id.

``RequestContext`` (ASGI middleware) takes a valid ``X-Request-ID`` header (1..128 printable
ASCII characters) or generates one (uuid4 hex), echoes it in the response header, keeps it in a
context variable (:func:`current_request_id`) and logs the request (``bridgesafe.request``) when
the response is sent. :class:`JsonFormatter` writes each record as one JSON object.
"""

from __future__ import annotations

import json
import logging
import re
import time
import uuid
from contextvars import ContextVar
from datetime import UTC, datetime
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

#: A client's request id is kept when it matches this (1..128 printable ASCII, no space).
_VALID_REQUEST_ID = re.compile(r"[!-~]{1,128}")

_request_id: ContextVar[str | None] = ContextVar("request_id", default=None)
request_log = logging.getLogger("bridgesafe.request")


def current_request_id() -> str | None:
    """Id of the request being handled (None outside a request)."""
    return _request_id.get()


def accepted_request_id(header: str | None) -> str:
    """The client's ``X-Request-ID`` when valid (1..128 printable ASCII), else a new uuid4 hex."""
    if header is not None and _VALID_REQUEST_ID.fullmatch(header):
        return header
    return uuid.uuid4().hex


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope["headers"]:
        if key == name:
            return value.decode("latin-1")
    return None


class RequestContext:
    """Pure ASGI middleware: request id in, out and in every log line; one access log line."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        request_id = accepted_request_id(_header(scope, b"x-request-id"))
        # Not reset afterwards: each request runs in its own task (its own context), and the
        # server error handler outside this middleware still reads the id.
        _request_id.set(request_id)
        scope.setdefault("state", {})["request_id"] = request_id
        started = time.perf_counter()
        status: int | None = None  # stays None when the client left before any answer
        failed = False

        async def send_with_id(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
                headers = [(k, v) for k, v in message.get("headers", [])
                           if k.lower() != b"x-request-id"]
                headers.append((b"x-request-id", request_id.encode()))
                message = {**message, "headers": headers}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        except BaseException:
            failed = True  # the server's error handler outside answers 500
            raise
        finally:
            if status is None and failed:
                status = 500
            client = scope.get("client")
            request_log.info(
                "%s %s %s", scope["method"], scope["path"], status,
                extra={"fields": {
                    "method": scope["method"],
                    "path": scope["path"],
                    "status": status,
                    "duration_ms": round((time.perf_counter() - started) * 1000.0, 3),
                    "client": f"{client[0]}:{client[1]}" if client else None,
                }},
            )


class JsonFormatter(logging.Formatter):
    """One JSON object per record: ``ts`` (RFC 3339 UTC), ``level``, ``logger``, ``message``,
    ``request_id`` (when in a request), the record's ``fields`` at top level, its ``audit``
    member and ``exc_info`` as ``exception``."""

    def format(self, record: logging.LogRecord) -> str:
        line: dict[str, Any] = {
            "ts": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        request_id = current_request_id()
        if request_id is not None:
            line["request_id"] = request_id
        fields = getattr(record, "fields", None)
        if isinstance(fields, dict):
            line.update(fields)
        audit = getattr(record, "audit", None)
        if audit is not None:
            line["audit"] = audit
        if record.exc_info:
            line["exception"] = self.formatException(record.exc_info)
        return json.dumps(line, default=str, ensure_ascii=False)


def log_config(level: str = "INFO") -> dict[str, Any]:
    """``logging.config.dictConfig`` for the server: every logger (the app's and uvicorn's)
    as JSON lines on stderr; uvicorn's own access log off (RequestContext writes it)."""
    handler = {"class": "logging.StreamHandler", "formatter": "json",
               "stream": "ext://sys.stderr"}
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "formatters": {"json": {"()": JsonFormatter}},
        "handlers": {"stderr": handler},
        "root": {"handlers": ["stderr"], "level": level},
        "loggers": {
            "uvicorn": {"handlers": [], "level": level, "propagate": True},
            "uvicorn.error": {"handlers": [], "level": level, "propagate": True},
            "uvicorn.access": {"handlers": [], "level": "WARNING", "propagate": False},
        },
    }
