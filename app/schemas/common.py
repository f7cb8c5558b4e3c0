"""Shared schema pieces: strict model config, bounded numbers, UTC-safe datetimes, errors."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    AwareDatetime,
    BaseModel,
    ConfigDict,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
)
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import PydanticCustomError, core_schema


class StrictModel(BaseModel):
    """Request base: unknown fields and non-finite numbers are refused."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def with_examples(*examples: dict[str, Any]) -> ConfigDict:
    """:class:`StrictModel` config plus OpenAPI request examples."""
    return ConfigDict(
        extra="forbid", allow_inf_nan=False, json_schema_extra={"examples": list(examples)}
    )


@dataclass(frozen=True)
class Range:
    """``Annotated`` marker: the number must lie in an interval, else one clear message.

    Pydantic's own ``ge``/``le`` errors name only the violated bound; this names the whole
    range, e.g. ``Input should be in [0.0001, 0.01]`` (``(`` and ``)`` mark open ends). The
    OpenAPI schema gets the same ``minimum``/``maximum`` (``exclusive...`` for open ends).
    """

    low: float
    high: float
    low_open: bool = False
    high_open: bool = False

    def text(self) -> str:
        """The interval, e.g. ``(0, 200]``."""
        left = "(" if self.low_open else "["
        right = ")" if self.high_open else "]"
        return f"{left}{self.low:.6g}, {self.high:.6g}{right}"

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in the interval."""
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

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


#: ISO 8601 datetime with a zone whose UTC instant lies in [UTC_MIN, UTC_MAX]; the value
#: keeps the client's offset (idempotency hashes the request as sent).
UtcSafeDatetime = Annotated[AwareDatetime, AfterValidator(_in_utc_range)]


class ErrorField(BaseModel):
    """One invalid field of a request."""

    field: str
    message: str


class ErrorBody(BaseModel):
    """The body of every non-2xx answer."""

    error: str
    detail: str
    fields: list[ErrorField] | None = None


#: ``responses=`` entry for routes, so /docs shows the error shape.
ERROR_RESPONSES: dict[int | str, dict[str, object]] = {
    code: {"model": ErrorBody, "description": text}
    for code, text in {
        401: "Missing or wrong X-API-Key",
        404: "Unknown resource",
        409: "Conflict with stored state",
        413: "Request body too large",
        422: "Invalid input (field and allowed range named)",
        503: "Not ready or admin disabled",
    }.items()
}


def _as_utc(value: datetime) -> datetime:
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


#: A stored instant in answers: always with its zone (UTC). SQLite gives back the naive UTC
#: value it was written with; this puts the zone back, so answers end in ``Z``.
StoredDatetime = Annotated[datetime, AfterValidator(_as_utc)]
