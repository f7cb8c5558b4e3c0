"""Shared schema pieces: strict model config, bounded numbers, UTC-safe datetimes, errors."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Annotated, Any

from fastapi import FastAPI
from pydantic import (
    AfterValidator,
    AwareDatetime,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
    Strict,
)
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import PydanticCustomError, core_schema

from app.bounds import Bounds
from app.errors import PROBLEM_MEDIA_TYPE


class StrictModel(BaseModel):
    """Request base: unknown fields, non-finite numbers and loose types are refused.

    Strict types: a JSON number is a number (``300`` or ``300.0`` for a float, never
    ``"300"`` or ``true``), a boolean is ``true``/``false``, an integer is no float and no
    boolean. Datetimes are ISO 8601 strings (:data:`UtcSafeDatetime`).
    """

    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False)


def with_examples(*examples: dict[str, Any]) -> ConfigDict:
    """:class:`StrictModel` config plus OpenAPI request examples."""
    return ConfigDict(
        strict=True, extra="forbid", allow_inf_nan=False,
        json_schema_extra={"examples": list(examples)},
    )


@dataclass(frozen=True)
class Range(Bounds):
    """``Annotated`` marker: the number must lie in an interval, else one clear message.

    Pydantic's own ``ge``/``le`` errors name only the violated bound; this names the whole
    range, e.g. ``Input should be in [0.0001, 0.01]`` (``(`` and ``)`` mark open ends). The
    OpenAPI schema gets the same ``minimum``/``maximum`` (``exclusive...`` for open ends).
    """

    def _check(self, value: float) -> float:
        if not self.contains(value):
            raise PydanticCustomError(
                "out_of_range", "Input should be in {range}", {"range": self.text()}
            )
        return value

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> core_schema.CoreSchema:
        return core_schema.no_info_after_validator_function(self._check, handler(source))

    def __get_pydantic_json_schema__(
        self, schema: core_schema.CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        out = handler(schema)
        out["exclusiveMinimum" if self.low_open else "minimum"] = self.low
        out["exclusiveMaximum" if self.high_open else "maximum"] = self.high
        return out


#: Earliest and latest instant a request may name (inclusive); converting the edges of
#: Python's datetime range to UTC overflows, and no train passes before 1970.
UTC_MIN = datetime(1970, 1, 1, tzinfo=UTC)
UTC_MAX = datetime(9999, 12, 30, 23, 59, 59, 999999, tzinfo=UTC)
UTC_RANGE_TEXT = (
    "Input should lie between 1970-01-01T00:00:00Z and 9999-12-30T23:59:59Z "
    "after conversion to UTC"
)


def _in_utc_range(value: datetime) -> datetime:
    try:
        utc = value.astimezone(UTC)
    except OverflowError:
        utc = None
    if utc is None or not UTC_MIN <= utc <= UTC_MAX:
        raise PydanticCustomError("datetime_out_of_range", UTC_RANGE_TEXT)
    return value


def _iso_string(value: Any) -> Any:
    if not isinstance(value, str | datetime):
        raise PydanticCustomError("datetime_type", "Input should be an ISO 8601 string")
    return value


#: ISO 8601 datetime with a zone whose UTC instant lies in [UTC_MIN, UTC_MAX]; the value
#: keeps the client's offset (idempotency hashes the request as sent). A string even in a
#: strict model (FastAPI validates the parsed JSON, where a datetime is a string); numbers
#: (Unix times) are refused.
UtcSafeDatetime = Annotated[
    AwareDatetime, Strict(False), BeforeValidator(_iso_string), AfterValidator(_in_utc_range)
]


class ErrorField(BaseModel):
    """One invalid field of a request."""

    field: str
    message: str


class Problem(BaseModel):
    """RFC 9457 problem details: the body of every non-2xx answer (application/problem+json)."""

    type: str = Field(description="The problem type: https://bridgesafe.example/problems/ "
                      "followed by `error` (an identifier, not a page)")
    title: str = Field(description="Short summary of the problem type")
    status: int = Field(ge=400, le=599, description="The HTTP status code")
    detail: str = Field(description="What went wrong in this request (field and allowed "
                        "range named)")
    instance: str = Field(description="The request path")
    error: str = Field(description="Machine-readable code, e.g. `not_found`, "
                       "`validation_error`, `out_of_domain`")
    fields: list[ErrorField] | None = Field(
        default=None, description="Validation problems: each invalid field and its message")
    request_id: str | None = Field(default=None, description="The request's X-Request-ID")


_PROBLEM_REF = {"$ref": "#/components/schemas/Problem"}
_ERROR_TEXT = {
    401: "Missing, wrong or revoked X-API-Key",
    403: "The API key lacks the scope this route needs",
    404: "Unknown resource",
    409: "Conflict with the stored state",
    413: "Request body too large",
    422: "Invalid input (field and allowed range named), unknown query parameter included",
    500: "Unexpected server error (logged)",
    503: "Not ready or admin disabled",
}


def error_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """``responses=`` of a route: the problems it can answer, ``codes`` plus 422 (every route
    refuses an unknown query parameter) and 500, as ``application/problem+json``."""
    return {
        code: {"description": _ERROR_TEXT[code],
               "content": {PROBLEM_MEDIA_TYPE: {"schema": _PROBLEM_REF}}}
        for code in sorted({*codes, 422, 500})
    }


def document_problems(app: FastAPI) -> None:
    """Add :class:`Problem` (and :class:`ErrorField`) to the app's OpenAPI components, where
    :func:`error_responses` refers to it."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        spec = build()  # cached by FastAPI as app.openapi_schema, completed here once
        schema = Problem.model_json_schema(ref_template="#/components/schemas/{model}")
        components = spec.setdefault("components", {}).setdefault("schemas", {})
        components.update(schema.pop("$defs", {}))
        components["Problem"] = schema
        return spec

    app.openapi = openapi  # type: ignore[method-assign]


def _as_utc(value: datetime) -> datetime:
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


#: A stored instant in answers: always with its zone (UTC). SQLite gives back the naive UTC
#: value it was written with; this puts the zone back, so answers end in ``Z``.
StoredDatetime = Annotated[datetime, AfterValidator(_as_utc)]
