"""Domain errors and the single handler that renders them as ``{"error", "detail"}``.

Services raise :class:`DomainError` subclasses and never ``HTTPException``; the
handlers below are the only place that maps errors to HTTP status codes.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException


class DomainError(Exception):
    """Base of every error the service reports to clients."""

    status_code = 400
    error = "bad_request"

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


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


class PayloadTooLarge(DomainError):
    """The request body exceeds the configured cap."""

    status_code = 413
    error = "payload_too_large"


def error_body(error: str, detail: str, **extra: Any) -> dict[str, Any]:
    """Build the one error body shape used by every non-2xx answer."""
    return {"error": error, "detail": detail, **extra}


def _field_name(loc: tuple[Any, ...]) -> str:
    parts = [str(p) for p in loc if p not in ("body",)]
    return ".".join(parts) if parts else "body"


def _describe(err: dict[str, Any]) -> str:
    """``field: message``; pydantic's messages state the violated bound or allowed values."""
    msg = str(err.get("msg", "invalid value"))
    return f"{_field_name(tuple(err.get('loc', ())))}: {msg}"


async def _domain_handler(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, DomainError)
    return JSONResponse(error_body(exc.error, exc.detail), status_code=exc.status_code)


async def _validation_handler(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    errors = list(exc.errors())
    fields = [
        {"field": _field_name(tuple(e.get("loc", ()))), "message": _describe(e)} for e in errors
    ]
    detail = "; ".join(f["message"] for f in fields[:5]) or "invalid request"
    return JSONResponse(error_body("validation_error", detail, fields=fields), status_code=422)


async def _http_handler(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    names = {404: "not_found", 405: "method_not_allowed", 413: "payload_too_large"}
    error = names.get(exc.status_code, "http_error")
    return JSONResponse(
        error_body(error, str(exc.detail)), status_code=exc.status_code, headers=exc.headers
    )


async def _unexpected_handler(request: Request, exc: Exception) -> JSONResponse:
    return JSONResponse(
        error_body("internal_error", "unexpected server error; it has been logged"),
        status_code=500,
    )


def install_error_handlers(app: FastAPI) -> None:
    """Register the handlers that render every error as ``{"error", "detail"}``."""
    app.add_exception_handler(DomainError, _domain_handler)
    app.add_exception_handler(RequestValidationError, _validation_handler)
    app.add_exception_handler(StarletteHTTPException, _http_handler)
    app.add_exception_handler(Exception, _unexpected_handler)
