"""Summary schemas: passage counts, verdicts and utilisation statistics per time bucket."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from app.schemas.common import StoredDatetime

#: Width of a summary bucket (UTC calendar hours, days or months).
Bucket = Literal["hour", "day", "month"]
#: How ``p95`` is defined (the same on SQLite and PostgreSQL).
P95_METHOD = "nearest rank: the ceil(0.95 n)-th smallest of the n values of the bucket"


class Statistic(BaseModel):
    """Maximum and 95th percentile of one quantity over the passages of a bucket that have it."""

    n: int = Field(description="Passages of the bucket with a value.")
    max: float
    p95: float = Field(description=P95_METHOD)


class SummaryBucket(BaseModel):
    """One UTC time bucket [start, end) of a bridge's stored passages."""

    start: StoredDatetime
    end: StoredDatetime
    passages: int
    verdicts: dict[str, int] = Field(description="Passages per verdict (every verdict listed).")
    utilisation: dict[str, Statistic] = Field(
        description="Per criterion (output with a limit), its utilisation (1): characteristic "
        "value / limit.")
    measured: dict[str, Statistic] = Field(
        description="Per output with measured values in the bucket, the measured response "
        "(output unit).")


class BridgeSummary(BaseModel):
    """A bridge's stored passages in buckets; buckets without passages are left out."""

    bridge_id: str
    bucket: Bucket
    since: StoredDatetime
    until: StoredDatetime
    p95_method: str = P95_METHOD
    buckets: list[SummaryBucket]
