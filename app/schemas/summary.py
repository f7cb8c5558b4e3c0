"""Summary schemas: passage counts, verdicts and utilisation statistics per time bucket."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from app.schemas.common import StoredDatetime

#: Width of a summary bucket (UTC calendar hours, days or months).
Bucket = Literal["hour", "day", "month"]
#: How ``p95`` is computed (the same on SQLite and PostgreSQL): from the rollups'
#: log-binned histograms (app.passage_rollup, bin ratio 1.01).
P95_METHOD = ("upper bound of the nearest-rank 95th percentile (the ceil(0.95 n)-th smallest "
              "of the n values of the bucket) within 1 %: the upper edge of the histogram bin "
              "(ratio 1.01) holding that value, at most max; never below the exact value")


class Statistic(BaseModel):
    """Maximum and 95th percentile of one quantity over the passages of a bucket that have it
    (n and max exact, p95 an upper bound within 1 %)."""

    n: int = Field(description="Passages of the bucket with a value.")
    max: float = Field(description="Largest value (exact).")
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
    """A bridge's passages in buckets; buckets without passages are left out. Whole UTC
    days and hours come from the daily and hourly rollups, which keep archived passages; a
    partial hour at either end of the window (since or until not on the hour) counts the
    stored passages only."""

    bridge_id: str
    bucket: Bucket
    since: StoredDatetime
    until: StoredDatetime
    p95_method: str = P95_METHOD
    buckets: list[SummaryBucket]
