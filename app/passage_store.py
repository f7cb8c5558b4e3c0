"""SQL of the passages table: contexts, stored answers, listings and their filters.

The answers are rebuilt from the typed columns by :mod:`app.passage_codec`; contexts are
immutable and content-addressed, so one process-wide cache serves every database.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import (
    BigInteger,
    ColumnElement,
    Connection,
    Select,
    cast,
    func,
    literal,
    select,
    true,
    tuple_,
    type_coerce,
)
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.engine import Dialect
from sqlalchemy.orm import Session

from app import passage_rollup as rollup
from app.db import driver_connection
from app.errors import InvalidInput
from app.orm import (
    EPOCH,
    MICROSECOND,
    PassageContextRow,
    UtcTimestamp,
    passage_contexts_table,
    passage_rollups_table,
    passages_table,
)
from app.passage_codec import criterion_code, decode
from app.vocab import VERDICTS

P = passages_table.c
R = passage_rollups_table.c
_contexts: dict[int, dict[str, Any]] = {}


def insert_contexts(conn: Connection, bodies: Mapping[int, dict[str, Any]]) -> None:
    """Store the contexts ``{id: body}`` a batch of passages refers to (known ones are kept)."""
    new = [{"id": cid, "body": body} for cid, body in bodies.items()]
    if not new:
        return
    dialect = conn.dialect.name
    table = passage_contexts_table
    stmt = (postgresql.insert(table) if dialect == "postgresql" else sqlite.insert(table))
    conn.execute(stmt.on_conflict_do_nothing(index_elements=["id"]), new)


def insert_passages(conn: Connection, rows: Sequence[Mapping[str, Any]]) -> None:
    """Insert passage rows (as :func:`app.passage_codec.encode` gives them, all with the same
    keys) in the caller's transaction, through the driver on the caller's connection
    (SQLAlchemy's execution of the 43-column insert took as long as the statement itself):
    each value bound by its column type's bind processor, as SQLAlchemy binds it, with the
    driver's placeholders (``$n`` on PostgreSQL: psycopg then does not parse the query).

    Raises
    ------
    sqlalchemy.exc.IntegrityError
        If a row's ``id`` or ``(bridge_id, client_passage_id)`` is taken (any other driver
        error as SQLAlchemy's class of it: :func:`app.db.driver_connection`).
    """
    keys = tuple(rows[0])
    sql, binds = _insert_plan(keys, conn.dialect)
    values = [tuple(v if bind is None or v is None else bind(v)
                    for bind, v in zip(binds, (row[k] for k in keys), strict=True))
              for row in rows]
    with driver_connection(conn, sql) as db:
        if conn.dialect.name == "sqlite":
            db.executemany(sql, values)
            return
        from psycopg import RawCursor

        with RawCursor(db) as cur:
            if len(values) == 1:  # executemany pipelines: slower for one row
                cur.execute(sql, values[0])
            else:
                cur.executemany(sql, values)


@functools.lru_cache(maxsize=16)
def _insert_plan(keys: tuple[str, ...], dialect: Dialect) -> tuple[str, tuple[Any, ...]]:
    """``INSERT INTO passages`` of the columns ``keys`` with the placeholders of
    ``dialect``'s driver, and each column's bind processor (``None``: the value as is)."""
    unknown = set(keys) - set(passages_table.c.keys())
    if unknown:
        raise ValueError(f"passages has no column {', '.join(sorted(unknown))}")
    marks = (["?"] * len(keys) if dialect.name == "sqlite"
             else [f"${i}" for i in range(1, len(keys) + 1)])
    sql = (f"INSERT INTO {passages_table.name} ({', '.join(keys)}) "
           f"VALUES ({', '.join(marks)})")
    return sql, tuple(passages_table.c[k].type.bind_processor(dialect) for k in keys)


def contexts(db: Session | Connection, ids: Iterable[int]) -> dict[int, dict[str, Any]]:
    """Context bodies by id (cached; read from the database on a miss)."""
    wanted = set(ids)
    missing = [cid for cid in wanted if cid not in _contexts]
    if missing:
        stmt = select(PassageContextRow.id, PassageContextRow.body).where(
            PassageContextRow.id.in_(missing))
        for cid, body in db.execute(stmt):
            _contexts[cid] = body
    return {cid: _contexts[cid] for cid in wanted}


def answers(db: Session | Connection, rows: Sequence[Any]) -> list[dict[str, Any]]:
    """The acknowledged answers of stored rows (``select(passages_table)`` rows), in order."""
    bodies = contexts(db, {r.context_id for r in rows})
    keys = list(rows[0]._fields) if rows else []
    return [decode(dict(zip(keys, r, strict=True)), bodies[r.context_id]) for r in rows]


def time_ordered(since: datetime | None, until: datetime | None, verdict: str | None,
                 governing_criterion: str | None) -> bool:
    """Whether a listing is in passage-time order (passed_at, then seq): with a time,
    verdict or criterion filter. Everything, or one bridge, is listed in storage order, so
    a client following the newest passages never misses one stored late with an old time."""
    return any(f is not None for f in (since, until, verdict, governing_criterion))


def after(order: str, position: tuple[int | None, int] | None) -> ColumnElement[bool]:
    """Rows after the cursor ``position`` (app.schemas.passages.CursorPosition) in the
    listing's order; all rows when None.

    Numbers are bound as 64-bit integers, so a cursor beyond any stored row matches no row
    (asc) or every row (desc) instead of overflowing.
    """
    if position is None:
        return true()
    passed_us, seq = position
    bound = literal(seq, BigInteger())
    if passed_us is None:
        return P.seq > bound if order == "asc" else P.seq < bound
    when = literal(EPOCH + passed_us * MICROSECOND, UtcTimestamp())
    row, cut = tuple_(P.passed_at, P.seq), tuple_(when, bound)
    return row > cut if order == "asc" else row < cut


def listing(
    bridge_id: str | None,
    since: datetime | None,
    until: datetime | None,
    verdict: str | None,
    governing_criterion: str | None,
    order: str,
) -> Select[Any]:
    """Stored passages matching the filters, in ``order`` (asc or desc) of storage, or of
    passage time when :func:`time_ordered`.

    Each filter, alone or with ``bridge_id``, is served by an index in that order
    (tests/app/store/test_plans.py).

    Raises
    ------
    InvalidInput
        ``since`` later than ``until``.
    """
    if since is not None and until is not None and since > until:
        raise InvalidInput("query.since: must not be later than until",
                           {"query.since": "query.since: must not be later than until"})
    keys = ([P.passed_at, P.seq] if time_ordered(since, until, verdict, governing_criterion)
            else [P.seq])
    stmt = select(passages_table).order_by(*(k if order == "asc" else k.desc() for k in keys))
    if bridge_id is not None:
        stmt = stmt.where(P.bridge_id == bridge_id)
    if since is not None:
        stmt = stmt.where(P.passed_at >= since.astimezone(UTC))
    if until is not None:
        stmt = stmt.where(P.passed_at < until.astimezone(UTC))
    if verdict is not None:
        stmt = stmt.where(P.verdict == verdict)
    if governing_criterion is not None:
        stmt = stmt.where(P.governing_criterion == criterion_code(governing_criterion))
    return stmt


def listed(db: Session | Connection, stmt: Select[Any], order: str,
           position: tuple[int | None, int] | None, limit: int) -> list[Any]:
    """At most ``limit`` rows of the :func:`listing` ``stmt`` in ``order`` after the cursor
    ``position`` (see :func:`after`)."""
    return list(db.execute(stmt.where(after(order, position)).limit(limit)))


def position_of(row: Any, time_order: bool) -> tuple[int | None, int]:
    """The cursor position of a listed row."""
    if not time_order:
        return None, row.seq
    return (row.passed_at - EPOCH) // MICROSECOND, row.seq


def by_client_ids(db: Session | Connection, keys: Sequence[tuple[str, str]]) -> dict[
        tuple[str, str], Any]:
    """Stored rows by ``(bridge_id, client_passage_id)``."""
    found: dict[tuple[str, str], Any] = {}
    for bridge_id in {b for b, _ in keys}:
        ids = [c for b, c in keys if b == bridge_id]
        stmt = select(passages_table).where(P.bridge_id == bridge_id,
                                            P.client_passage_id.in_(ids))
        for row in db.execute(stmt):
            found[(row.bridge_id, row.client_passage_id)] = row
    return found


def by_id(db: Session | Connection, passage_id: str) -> Any | None:
    """The stored row of one passage, or None."""
    return db.execute(select(passages_table).where(P.id == passage_id)).first()


#: Microseconds per summary bucket on SQLite (months are calendar months, see _bucket_start).
_MICROS = {"hour": 3_600_000_000, "day": 86_400_000_000}
_STEP = {"hour": timedelta(hours=1), "day": timedelta(days=1)}


def _bucket_start(dialect: str, bucket: str, at: ColumnElement[Any]) -> ColumnElement[Any]:
    """SQL of the UTC start of the bucket holding the time ``at`` (a UtcTimestamp column):
    integer microseconds on SQLite, a timestamp without zone (UTC) on PostgreSQL."""
    if dialect == "postgresql":
        return func.date_trunc(bucket, func.timezone("UTC", at))
    micros = type_coerce(at, BigInteger())
    if bucket == "month":
        seconds = func.strftime("%s", micros // 1_000_000, "unixepoch", "start of month")
        return cast(seconds, BigInteger) * 1_000_000
    return (micros // _MICROS[bucket]) * _MICROS[bucket]


def bucket_floor(t: datetime, bucket: str) -> datetime:
    """Start of the UTC hour, day or month holding ``t`` (aware)."""
    t = t.astimezone(UTC).replace(minute=0, second=0, microsecond=0)
    if bucket == "hour":
        return t
    t = t.replace(hour=0)
    return t if bucket == "day" else t.replace(day=1)


@dataclass
class SummaryBucket:
    """Aggregates of one bucket of :func:`summary_rows`: the passage count, the count per
    verdict, and per quantity with values ``(n, max, p95)``."""

    start: datetime
    passages: int
    verdicts: dict[str, int]
    stats: dict[str, tuple[int, float, float]]


def _ceil(t: datetime, width: str) -> datetime:
    """Start of the first UTC hour or day that begins at or after ``t``."""
    floor = bucket_floor(t, width)
    return floor if floor == t else floor + _STEP[width]


def _rollup_ranges(since: datetime, until: datetime, bucket: str,
                   ) -> list[tuple[rollup.Level, datetime, datetime]]:
    """The whole days (for day and month buckets) and the other whole hours of the window
    ``[since, until)``, each with the rollup level that holds them (empty ranges left out)."""
    first, last = _ceil(since, "hour"), max(bucket_floor(until, "hour"), _ceil(since, "hour"))
    day_lo, day_hi = _ceil(since, "day"), bucket_floor(until, "day")
    if bucket == "hour" or day_lo >= day_hi:
        ranges = [(rollup.HOURLY, first, last)]
    else:
        ranges = [(rollup.HOURLY, first, day_lo), (rollup.DAILY, day_lo, day_hi),
                  (rollup.HOURLY, day_hi, last)]
    return [(level, lo, hi) for level, lo, hi in ranges if lo < hi]


def summary_rows(db: Session, bridge_id: str, since: datetime, until: datetime,
                 bucket: str) -> list[SummaryBucket]:
    """Aggregates of a bridge's passages with ``since <= passed_at < until`` per bucket, in
    time order (buckets without passages left out).

    The whole UTC days of the window (for day and month buckets) come from the daily
    rollup, the other whole hours from the hourly one (app.passage_rollup, which keeps
    archived passages): counts and maxima summed and maximised in SQL over the rollup's
    primary-key range, histograms merged in numpy. The partial hours at either end
    (``since`` or ``until`` not on the hour) come from the stored passages, reduced by the
    same code. Counts and maxima are exact; p95 is the upper edge of the histogram bin that
    holds the nearest-rank 95th percentile (the ceil(0.95 n)-th smallest value), capped at
    the maximum: at most 1 % above the exact value, never below it.
    """
    dialect = db.get_bind().dialect.name
    since, until = since.astimezone(UTC), until.astimezone(UTC)
    first = _ceil(since, "hour")
    last = max(bucket_floor(until, "hour"), first)
    totals: dict[datetime, dict[str, Any]] = {}
    parts: list[rollup.Histograms] = []
    index: dict[datetime, int] = {}

    def group(start: datetime) -> int:
        return index.setdefault(start, len(index))

    def add(start: datetime, columns: Mapping[Any, Any]) -> None:
        totals[start] = (rollup.merge(totals[start], columns) if start in totals
                         else dict(columns))

    counted = ["passages", *(f"n_{v}" for v in VERDICTS), *(f"n_{q}" for q in rollup.QUANTITIES)]
    for level, lo, hi in _rollup_ranges(since, until, bucket):
        c = level.table.c
        start_of = _bucket_start(dialect, bucket, level.key).label("start")
        window = (c.bridge_id == bridge_id, level.key >= lo, level.key < hi)
        stmt = (select(start_of, *[func.sum(c[n]).label(n) for n in counted],
                       *[func.max(c[f"max_{q}"]).label(f"max_{q}") for q in rollup.QUANTITIES])
                .where(*window).group_by(start_of))
        by_sql_start = {}  # group by bucket start as the SQL gives it
        for r in db.execute(stmt):
            start = bucket_datetime(r.start)
            add(start, r._mapping)
            by_sql_start[r.start] = group(start)
        blobs = db.execute(select(start_of, c.histograms).where(*window)).all()
        if blobs:  # any order; unpacked as tuples (a Row's attribute access is slower)
            starts, histograms = zip(*blobs, strict=True)
            parts.append(rollup.parse(histograms, [by_sql_start[s] for s in starts]))
    for lo, hi in ((since, min(first, until)), (last, until)):  # disjoint; empty or in an hour
        if lo >= hi:
            continue
        stmt = select(P.bridge_id, P.passed_at, P.verdict, *(P[q] for q in rollup.QUANTITIES)
                      ).where(P.bridge_id == bridge_id, P.passed_at >= lo, P.passed_at < hi)
        for hour in rollup.hours(r._mapping for r in db.execute(stmt)):
            start = bucket_floor(lo, bucket)
            parts.append(rollup.Histograms.of(hour.counts, group(start)))
            add(start, hour.columns)
    p95 = rollup.Histograms.concat(parts).p95()
    out = []
    for start in sorted(totals):
        t = totals[start]
        stats = {}
        for i, q in enumerate(rollup.QUANTITIES):
            if t[f"n_{q}"]:
                top = t[f"max_{q}"]
                stats[q] = (int(t[f"n_{q}"]), top, min(p95[(index[start], i)], top))
        out.append(SummaryBucket(start, int(t["passages"]),
                                 {v: int(t[f"n_{v}"]) for v in VERDICTS}, stats))
    return out


def bucket_datetime(start: Any) -> datetime:
    """A bucket start of the summary's SQL (µs on SQLite, a naive UTC timestamp on
    PostgreSQL) as an aware UTC datetime."""
    if isinstance(start, datetime):
        return start.replace(tzinfo=UTC)
    return EPOCH + int(start) * MICROSECOND
