"""SQL of the passages table: contexts, stored answers, listings and their filters.

The answers are rebuilt from the typed columns by :mod:`app.passage_codec`; contexts are
immutable and content-addressed, so one process-wide cache serves every database.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    BigInteger,
    ColumnElement,
    Connection,
    Select,
    case,
    cast,
    func,
    literal,
    select,
    true,
    tuple_,
    type_coerce,
)
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session

from app.errors import InvalidInput
from app.orm import (
    EPOCH,
    MICROSECOND,
    PassageContextRow,
    UtcTimestamp,
    passage_contexts_table,
    passages_table,
    response_column,
)
from app.passage_codec import criterion_code, decode
from app.vocab import OUTPUT_NAMES, VERDICTS

P = passages_table.c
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


def _bucket_start(dialect: str, bucket: str) -> ColumnElement[Any]:
    """SQL of the UTC start of a passage's bucket: integer microseconds on SQLite, a
    timestamp without zone (UTC) on PostgreSQL."""
    if dialect == "postgresql":
        return func.date_trunc(bucket, func.timezone("UTC", P.passed_at))
    micros = type_coerce(P.passed_at, BigInteger())
    if bucket == "month":
        seconds = func.strftime("%s", micros // 1_000_000, "unixepoch", "start of month")
        return cast(seconds, BigInteger) * 1_000_000
    return (micros // _MICROS[bucket]) * _MICROS[bucket]


def summary_rows(db: Session, bridge_id: str, since: datetime, until: datetime,
                 bucket: str) -> tuple[list[Any], dict[str, dict[Any, float]]]:
    """Aggregates of a bridge's passages with ``since <= passed_at < until`` per bucket.

    Returns the rows of the aggregate query (``start``, ``passages``, ``n_<verdict>``, and
    per quantity column ``n_<column>`` and ``max_<column>``), and per quantity column the
    nearest-rank 95th percentile by bucket start. Everything is computed in SQL:
    ``percentile_disc`` on PostgreSQL, a ranking window on SQLite (which has no percentile).
    """
    dialect = db.get_bind().dialect.name
    start = _bucket_start(dialect, bucket).label("start")
    where = (P.bridge_id == bridge_id, P.passed_at >= since, P.passed_at < until)
    columns = summary_columns()
    aggregates = [
        func.count().label("passages"),
        *[func.sum(case((P.verdict == v, 1), else_=0)).label(f"n_{v}") for v in VERDICTS],
        *[func.count(P[c]).label(f"n_{c}") for c in columns],
        *[func.max(P[c]).label(f"max_{c}") for c in columns],
    ]
    if dialect == "postgresql":
        aggregates += [func.percentile_disc(0.95).within_group(P[c]).label(f"p95_{c}")
                       for c in columns]
    stmt = select(start, *aggregates).where(*where).group_by(start).order_by(start)
    rows = list(db.execute(stmt))
    if dialect == "postgresql":
        return rows, {c: {r.start: getattr(r, f"p95_{c}") for r in rows} for c in columns}
    p95: dict[str, dict[Any, float]] = {}
    for c in columns:
        ranked = (select(start, P[c].label("v"),
                         func.row_number().over(partition_by=start, order_by=P[c]).label("rn"),
                         func.count().over(partition_by=start).label("n"))
                  .where(*where, P[c].is_not(None)).subquery())
        # nearest rank ceil(0.95 n) in integer arithmetic (SQLite divides integers exactly)
        pick = select(ranked.c.start, ranked.c.v).where(
            ranked.c.rn == (ranked.c.n * 95 + 99) // 100)
        p95[c] = {s: v for s, v in db.execute(pick)}
    return rows, p95


def bucket_datetime(start: Any) -> datetime:
    """A bucket start of :func:`summary_rows` as an aware UTC datetime."""
    if isinstance(start, datetime):
        return start.replace(tzinfo=UTC)
    return EPOCH + int(start) * MICROSECOND


def summary_columns() -> list[str]:
    """The passage columns a summary reports: each output's utilisation and measured value."""
    return [response_column(o, k) for o in OUTPUT_NAMES for k in ("utilisation", "measured")]
