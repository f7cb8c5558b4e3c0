"""Hourly and daily rollups of the stored passages: what a summary needs of each
bridge-hour and bridge-day.

One ``passage_rollups`` row (app.orm) per bridge and UTC hour with passages, and one
``passage_rollups_daily`` row per bridge and UTC day, each with the passage count, the count
per verdict, and per summary quantity (:data:`QUANTITIES`: each output's utilisation and
measured value) the number of values ``n_<q>`` and their maximum ``max_<q>`` (both exact),
and the log-binned histograms of all quantities packed in one ``histograms`` blob. A day's
row is the sum of its hours' rows. The passage writer merges each commit's passages into
the rows of their hours and days in the same transaction (:func:`add`); :func:`rebuild`
recomputes the hours from the stored passages and the days from the hours. The archive
deletes passages but not their rollups, so summaries still cover archived hours.

Histogram bins (ratio :data:`GAMMA` = 1.01): bin ``k`` holds the values in
``(GAMMA**(k-1), GAMMA**k]``, so the upper edge of a value's bin exceeds it by less than 1 %;
bin :data:`ZERO_BIN` (-32768) holds the values <= 0 (a utilisation can be 0; measured values
are > 0), bin -32767 everything in ``(0, GAMMA**-32767]`` and bin 32767 everything above
``GAMMA**32766`` (upper edge infinite): the 1 % holds between 1e-141 and 1e141.

Blob layout (little-endian): byte 0 the layout version (:data:`LAYOUT_VERSION` = 1), byte 1
the width ``w`` of a count in bytes (1, 2 or 4: the fewest holding the largest count), then
records ``(uint8 position of the quantity in QUANTITIES, int16 bin, uint<8w> count)`` sorted
by quantity and bin, one per non-empty bin (4 bytes a record at w = 1). Records of one layout
concatenate, so the blobs of a whole summary are parsed by one ``numpy.frombuffer`` per layout.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import (
    Connection,
    Select,
    Table,
    delete,
    insert,
    select,
)
from sqlalchemy.orm import Session

from app.db import driver_connection
from app.orm import (
    EPOCH,
    MICROSECOND,
    passage_rollups_daily_table,
    passage_rollups_table,
    passages_table,
    response_column,
)
from app.vocab import OUTPUT_NAMES, VERDICTS

#: The summarised passage columns: each output's utilisation (1) and measured value (output
#: unit), in this order (a histogram record names a quantity by its position here).
QUANTITIES: tuple[str, ...] = tuple(response_column(o, k) for o in OUTPUT_NAMES
                                    for k in ("utilisation", "measured"))
#: Ratio of consecutive bin edges.
GAMMA = 1.01
LAYOUT_VERSION = 1
ZERO_BIN = -32768
_LOWEST, _HIGHEST = -32767, 32767
_LOG_GAMMA = float(np.log(GAMMA))
HOUR_US = 3_600_000_000
DAY_US = 24 * HOUR_US
#: Bins of one quantity (int16 bin numbers) and the cells of one dense table of
#: :meth:`Histograms.p95` (32 MB of float64).
_BINS = 1 << 16
_DENSE_CELLS = 4_000_000
#: Records of a blob from which :func:`add_counts` merges in numpy (measured crossover).
_NUMPY_RECORDS = 150
#: Rows read at a time by :func:`rebuild`.
_CHUNK = 50_000
R = passage_rollups_table.c
P = passages_table.c
_VERDICT_COLUMN = {v: f"n_{v}" for v in VERDICTS}
_VERDICT_INDEX = {v: i for i, v in enumerate(VERDICTS)}
_QUANTITY_COLUMNS = [(q, f"n_{q}", f"max_{q}") for q in QUANTITIES]
#: The value columns of a rollup row in table order: the counts, then the maxima.
_COUNTED = ["passages", *_VERDICT_COLUMN.values(), *(n for _, n, _ in _QUANTITY_COLUMNS)]
_MAXIMA = [m for _, _, m in _QUANTITY_COLUMNS]
#: The counted columns of an hour without passages.
_ZERO: dict[str, Any] = {"passages": 0, **{f"n_{v}": 0 for v in VERDICTS},
                         **{f"n_{q}": 0 for q in QUANTITIES},
                         **{f"max_{q}": None for q in QUANTITIES}}


_COUNT = {1: "B", 2: "H", 4: "I"}
_RECORDS = {w: np.dtype([("q", "u1"), ("k", "<i2"), ("c", f"<u{w}")]) for w in _COUNT}
#: Upper edge of every bin, indexed by bin - ZERO_BIN (one table, so every path bins and
#: bounds alike: libm's and numpy's pow differ in the last bit for some bins).
_EDGES = np.power(GAMMA, np.arange(ZERO_BIN, _HIGHEST + 1, dtype=np.float64))
_EDGES[0], _EDGES[-1] = 0.0, np.inf
_EDGE = _EDGES.tolist()
#: A histogram of one hour: count by (position in QUANTITIES, bin).
Counts = dict[tuple[int, int], int]


def upper_edges(bins: NDArray[np.int64]) -> NDArray[np.float64]:
    """Upper edge of each bin: 0 for :data:`ZERO_BIN`, infinity for the highest bin."""
    return _EDGES[bins - ZERO_BIN]


def bin_of(value: float) -> int:
    """The bin of a value: the k with ``edge(k - 1) < value <= edge(k)`` exactly (the
    logarithm's rounding corrected against the edge table)."""
    if value <= 0:
        return ZERO_BIN
    k = min(max(math.ceil(math.log(value) / _LOG_GAMMA), _LOWEST), _HIGHEST)
    if value > _EDGE[k - ZERO_BIN]:
        k += 1
    elif value <= _EDGE[k - 1 - ZERO_BIN]:
        k -= 1
    return k


def pack(counts: Counts) -> bytes:
    """The blob of one hour's histograms (layout: the module docstring)."""
    top = max(counts.values(), default=0)
    width = 1 if top < 1 << 8 else 2 if top < 1 << 16 else 4
    items = sorted(counts.items())
    fmt = f"<BB{len(items) * ('Bh' + _COUNT[width])}"
    return struct.pack(fmt, LAYOUT_VERSION, width, *(x for (q, k), c in items for x in (q, k, c)))


def _records(blob: bytes) -> NDArray[Any]:
    """The records of a blob as a numpy structured array (fields q, k, c).

    Raises
    ------
    ValueError
        A blob of an unknown layout version or count width.
    """
    if blob[0] != LAYOUT_VERSION or blob[1] not in _COUNT:
        raise ValueError(f"passage rollup: unknown histogram layout {blob[:2]!r}")
    return np.frombuffer(blob, dtype=_RECORDS[blob[1]], offset=2)


def unpack(blob: bytes) -> Counts:
    """Inverse of :func:`pack`.

    Raises
    ------
    ValueError
        A blob of an unknown layout version or count width.
    """
    r = _records(blob)
    return dict(zip(zip(r["q"].tolist(), r["k"].tolist(), strict=True), r["c"].tolist(),
                    strict=True))


def add_counts(blob: bytes, counts: Counts) -> bytes:
    """``pack(unpack(blob) + counts)`` in numpy: a busy hour's blob holds a thousand bins,
    too many to unpack and sort in Python on every commit. The blob's records are sorted and
    unique, so the few new ones are placed by a binary search. Below
    :data:`_NUMPY_RECORDS` records Python's dict is the faster way."""
    old = _records(blob)
    if len(old) < _NUMPY_RECORDS:
        merged = unpack(blob)
        for key, c in counts.items():
            merged[key] = merged.get(key, 0) + c
        return pack(merged)
    keys = (old["q"].astype(np.int64) << 16) + old["k"] - ZERO_BIN
    new = np.array(sorted(((q << 16) + k - ZERO_BIN, c) for (q, k), c in counts.items()),
                   dtype=np.int64).reshape(-1, 2)
    at = np.searchsorted(keys, new[:, 0])
    hit = at < len(keys)
    hit[hit] = keys[at[hit]] == new[hit, 0]
    if hit.all() and int(old["c"][at].max()) + int(new[:, 1].max()) < 1 << 8 * blob[1]:
        # every bin already there and no count outgrows the width: counts added in place
        out_blob = bytearray(blob)
        np.frombuffer(out_blob, old.dtype, offset=2)["c"][at] += new[:, 1].astype(old.dtype["c"])
        return bytes(out_blob)
    total = old["c"].astype(np.int64)
    total[at[hit]] += new[hit, 1]
    keys = np.insert(keys, at[~hit], new[~hit, 0])
    total = np.insert(total, at[~hit], new[~hit, 1])
    top = int(total.max(initial=0))
    width = 1 if top < 1 << 8 else 2 if top < 1 << 16 else 4
    out = np.empty(len(keys), dtype=_RECORDS[width])
    out["q"], out["k"], out["c"] = keys >> 16, (keys & 0xFFFF) + ZERO_BIN, total
    return bytes((LAYOUT_VERSION, width)) + out.tobytes()


@dataclass
class Histograms:
    """Sparse histograms of several groups and quantities: entries (group, quantity, bin,
    count), the same (group, quantity, bin) possibly in several entries."""

    group: NDArray[np.int64]
    quantity: NDArray[np.int64]
    bin: NDArray[np.int64]
    count: NDArray[np.int64]

    @staticmethod
    def concat(parts: Sequence[Histograms]) -> Histograms:
        """All entries of ``parts`` (not merged)."""
        if not parts:
            empty = np.zeros(0, np.int64)
            return Histograms(empty, empty, empty, empty)
        if len(parts) == 1:
            return parts[0]
        return Histograms(*(np.concatenate([getattr(p, f) for p in parts])
                            for f in ("group", "quantity", "bin", "count")))

    def p95(self) -> dict[tuple[int, int], float]:
        """Per (group, quantity), the upper edge of the bin holding the nearest-rank 95th
        percentile (the ceil(0.95 n)-th smallest of the n counted values).

        Without sorting: the (quantity, bin) pairs present are numbered in their order through
        a lookup table over every possible pair, the counts summed into a dense (group, pair)
        table (a chunk of groups at a time, at most :data:`_DENSE_CELLS` cells), and each
        quantity's run of pairs cumulated along the bins.
        """
        if not len(self.count):
            return {}
        pair = self.quantity * _BINS + (self.bin - ZERO_BIN)
        present = np.flatnonzero(np.bincount(pair, minlength=len(QUANTITIES) * _BINS))
        column = np.empty(len(QUANTITIES) * _BINS, np.int64)
        column[present] = np.arange(len(present))
        column = column[pair]
        width = len(present)
        runs = np.searchsorted(present // _BINS, np.arange(len(QUANTITIES) + 1))
        edges = upper_edges(present % _BINS + ZERO_BIN)
        n_groups = int(self.group.max()) + 1
        chunk = max(1, _DENSE_CELLS // width)
        out: dict[tuple[int, int], float] = {}
        for g0 in range(0, n_groups, chunk):
            rows = min(chunk, n_groups - g0)
            picked = slice(None) if rows == n_groups else (
                (self.group >= g0) & (self.group < g0 + rows))
            dense = np.bincount((self.group[picked] - g0) * width + column[picked],
                                weights=self.count[picked], minlength=rows * width)
            dense = dense.reshape(rows, width)  # float64: exact for counts below 2**53
            for q in range(len(QUANTITIES)):
                lo, hi = runs[q], runs[q + 1]
                if lo == hi:
                    continue
                cum = np.cumsum(dense[:, lo:hi], axis=1)
                n = cum[:, -1].astype(np.int64)
                has = np.flatnonzero(n)
                rank = (95 * n[has] + 99) // 100
                at = np.argmax(cum[has] >= rank[:, None], axis=1)
                for g, e in zip((has + g0).tolist(), edges[lo + at].tolist(), strict=True):
                    out[(g, q)] = e
        return out

    @staticmethod
    def of(counts: Counts, group: int) -> Histograms:
        """The histograms of one hour as entries of ``group``."""
        keys = np.array(list(counts), np.int64).reshape(len(counts), 2)
        return Histograms(np.full(len(counts), group, np.int64), keys[:, 0], keys[:, 1],
                          np.array(list(counts.values()), np.int64))


def parse(blobs: Sequence[bytes], groups: Sequence[int]) -> Histograms:
    """The histograms of ``blobs``, the i-th counted in group ``groups[i]``.

    Raises
    ------
    ValueError
        A blob of an unknown layout version or count width.
    """
    widths = [b[1] if b[0] == LAYOUT_VERSION else 0 for b in blobs]
    kinds = set(widths)
    parts = []
    for width in kinds:
        if width not in _RECORDS:
            bad = blobs[widths.index(width)][:2]
            raise ValueError(f"passage rollup: unknown histogram layout {bad!r}")
        chosen, owners = (blobs, groups) if len(kinds) == 1 else (
            [b for b, w in zip(blobs, widths, strict=True) if w == width],
            [g for g, w in zip(groups, widths, strict=True) if w == width])
        dtype = _RECORDS[width]
        records = np.frombuffer(b"".join([b[2:] for b in chosen]), dtype)
        sizes = (np.fromiter(map(len, chosen), np.int64, len(chosen)) - 2) // dtype.itemsize
        parts.append(Histograms(np.repeat(np.asarray(owners, np.int64), sizes),
                                records["q"].astype(np.int64), records["k"].astype(np.int64),
                                records["c"].astype(np.int64)))
    return Histograms.concat(parts)


def _when(micros: int) -> datetime:
    return EPOCH + micros * MICROSECOND


def _micros(value: datetime | int) -> int:
    """µs since 1970 of a passage time (an aware datetime, a naive one in UTC, or µs)."""
    if isinstance(value, datetime):
        aware = value if value.tzinfo is not None else value.replace(tzinfo=UTC)
        return (aware - EPOCH) // MICROSECOND
    return int(value)


class Level:
    """One rollup table: rows of ``width_us`` µs (an hour or a day) keyed by ``key``, with
    the statements that read and write it built once (building and keying a statement costs
    more than running it here)."""

    def __init__(self, table: Table, key: str, width_us: int) -> None:
        self.table, self.width_us = table, width_us
        self.key = table.c[key]
        self.insert = insert(table)
        # PostgreSQL through the driver with $n placeholders (psycopg parses a %s query of
        # over 4 KB on every execution; this one is 7 KB): a row inserted, or (its key taken)
        # locked and its counts added and maxima kept in SQL (GREATEST ignores NULL); either
        # way its stored histograms and new passage count returned, so the rows that existed
        # are known
        name, columns = table.name, ["bridge_id", key, *_VALUES]
        self.pg_upsert = (
            f"INSERT INTO {name} ({', '.join(columns)}) "
            f"VALUES ({', '.join(f'${i}' for i in range(1, len(columns) + 1))}) "
            f"ON CONFLICT (bridge_id, {key}) DO UPDATE SET "
            + ", ".join([*(f"{n} = {name}.{n} + EXCLUDED.{n}" for n in _COUNTED),
                         *(f"{m} = GREATEST({name}.{m}, EXCLUDED.{m})" for m in _MAXIMA)])
            + " RETURNING passages, histograms")
        self.pg_update_histograms = (f"UPDATE {name} SET histograms = $1 "
                                     f"WHERE bridge_id = $2 AND {key} = $3")
        # The same on SQLite through the driver (the key as stored: µs since 1970);
        # SQLAlchemy's execution costs some 0.2 ms a statement here, the driver's 0.02 ms.
        self.sqlite_select = (f"SELECT {', '.join(_VALUES)} FROM {table.name} "
                              f"WHERE bridge_id = ? AND {key} = ?")
        self.sqlite_insert = (f"INSERT INTO {table.name} (bridge_id, {key}, "
                              f"{', '.join(_VALUES)}) "
                              f"VALUES ({', '.join('?' * (2 + len(_VALUES)))})")
        self.sqlite_update = (f"UPDATE {table.name} SET "
                              f"{', '.join(f'{v} = ?' for v in _VALUES)} "
                              f"WHERE bridge_id = ? AND {key} = ?")


_VALUES = [c.name for c in passage_rollups_table.columns][2:]
HOURLY = Level(passage_rollups_table, "hour", HOUR_US)
DAILY = Level(passage_rollups_daily_table, "day", DAY_US)


@dataclass
class Rollup:
    """The rollup of one bridge and hour or day (start in µs since 1970): its counted
    columns (``passages``, ``n_<verdict>``, ``n_<quantity>``, ``max_<quantity>``) and
    histograms."""

    bridge_id: str
    start_us: int
    columns: dict[str, Any]
    counts: Counts


def hours(rows: Iterable[Mapping[Any, Any]]) -> list[Rollup]:
    """The rollup of each (bridge, hour) of passage ``rows`` (mappings with ``bridge_id``,
    ``passed_at``, ``verdict`` and the :data:`QUANTITIES` columns), in key order."""
    found: dict[tuple[str, int], Rollup] = {}
    for row in rows:
        key = (row["bridge_id"], _micros(row["passed_at"]) // HOUR_US * HOUR_US)
        hour = found.get(key)
        if hour is None:
            hour = found[key] = Rollup(*key, dict(_ZERO), {})
        columns, counts = hour.columns, hour.counts
        columns["passages"] += 1
        columns[_VERDICT_COLUMN[row["verdict"]]] += 1
        for i, (q, n_q, max_q) in enumerate(_QUANTITY_COLUMNS):
            value = row[q]
            if value is None:
                continue
            columns[n_q] += 1
            if columns[max_q] is None or value > columns[max_q]:
                columns[max_q] = value
            k = (i, bin_of(value))
            counts[k] = counts.get(k, 0) + 1
    return [found[k] for k in sorted(found)]


def coarsen(parts: Iterable[Rollup], width_us: int) -> list[Rollup]:
    """The rollups ``parts`` (e.g. hours) summed per bridge and ``width_us`` (e.g. days),
    in key order."""
    found: dict[tuple[str, int], Rollup] = {}
    for part in parts:
        key = (part.bridge_id, part.start_us // width_us * width_us)
        into = found.get(key)
        if into is None:
            found[key] = Rollup(*key, dict(part.columns), dict(part.counts))
            continue
        into.columns = merge(into.columns, part.columns)
        for k, c in part.counts.items():
            into.counts[k] = into.counts.get(k, 0) + c
    return [found[k] for k in sorted(found)]


def merge(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    """Counted columns of two parts of one bucket together (counts added, maxima of both)."""
    out = {k: a[k] + b[k] for k in ("passages", *_VERDICT_COLUMN.values())}
    for _, n_q, max_q in _QUANTITY_COLUMNS:
        out[n_q] = a[n_q] + b[n_q]
        out[max_q] = b[max_q] if a[max_q] is None else a[max_q] if b[max_q] is None else max(
            a[max_q], b[max_q])
    return out


def _merged(stored: Mapping[str, Any], part: Rollup) -> dict[str, Any]:
    """The value columns of a stored rollup row with ``part``'s passages added."""
    return {**merge(stored, part.columns),
            "histograms": add_counts(stored["histograms"], part.counts)}


def add(conn: Connection, rows: Sequence[Mapping[str, Any]]) -> None:
    """Merge passage rows (as inserted: app.passage_codec.encode) into the rollups of their
    hours and days, in the caller's transaction, after the rows were inserted.

    Safe with several processes writing: on PostgreSQL each level's rows are upserted in
    key order (``ON CONFLICT DO UPDATE``: never a unique violation; an existing row is
    locked, its counts added and maxima kept in SQL, its histograms returned), hours before
    days, so two writers cannot deadlock; the histograms of the rows that existed are then
    merged in Python and updated. SQLite has one writer at a time and the caller's insert
    holds its write lock. On both the statements go to the driver on the caller's
    connection (SQLAlchemy's events do not see them).
    """
    new = hours(rows)
    levels = ((HOURLY, new), (DAILY, coarsen(new, DAY_US)))
    with driver_connection(conn) as db:
        if conn.dialect.name == "sqlite":
            for level, parts in levels:
                _add_sqlite(db, level, parts)
        else:
            _add_postgresql(db, levels)


def _add_postgresql(db: Any, levels: Sequence[tuple[Level, Sequence[Rollup]]]) -> None:
    """:func:`add` on a ``psycopg`` connection, in one pipeline: every row upserted (hours,
    then days, each in key order), then the merged histograms of the rows that existed
    updated; the server gets the statements in that order, the client waits twice."""
    from psycopg import RawCursor

    with db.pipeline():
        upserts = []
        for level, new in levels:
            for h in new:
                cur = RawCursor(db)
                cur.execute(level.pg_upsert, (h.bridge_id, _when(h.start_us),
                                              *(h.columns[c] for c in _VALUES[:-1]),
                                              pack(h.counts)))
                upserts.append((level, h, cur))
        for level, h, cur in upserts:
            returned = cur.fetchone()
            assert returned is not None  # RETURNING gives the row inserted or updated
            passages, histograms = returned
            if passages != h.columns["passages"]:  # it existed: its old histograms
                RawCursor(db).execute(level.pg_update_histograms, (
                    add_counts(histograms, h.counts), h.bridge_id, _when(h.start_us)))


def _add_sqlite(db: Any, level: Level, new: Sequence[Rollup]) -> None:
    """:func:`add` of one level on a ``sqlite3`` connection: each row read, then inserted
    or updated."""
    fresh, changed = [], []
    for h in new:
        old = db.execute(level.sqlite_select, (h.bridge_id, h.start_us)).fetchone()
        if old is None:
            values = {**h.columns, "histograms": pack(h.counts)}
            fresh.append((h.bridge_id, h.start_us, *(values[c] for c in _VALUES)))
        else:
            values = _merged(dict(zip(_VALUES, old, strict=True)), h)
            changed.append((*(values[c] for c in _VALUES), h.bridge_id, h.start_us))
    if fresh:
        db.executemany(level.sqlite_insert, fresh)
    if changed:
        db.executemany(level.sqlite_update, changed)


def rebuild(conn: Connection | Session, bridge_id: str | None = None) -> int:
    """Recompute the hourly rollups of one bridge (or of all) from its stored passages,
    then the daily ones from the hourly; returns the number of rows written.

    The rollups of the bridge are replaced, so hours whose passages were archived lose
    theirs: for databases without archived passages (tests, benchmarks).
    """
    return rebuild_hours(conn, bridge_id) + rebuild_days(conn, bridge_id)


def _cut(rows: list[Any], width_us: int) -> int:
    """How many of the key-ordered ``rows`` (bridge, time first) precede the last row's
    bridge and ``width_us`` slot, which may continue in the next chunk."""
    last = (rows[-1][0], _micros(rows[-1][1]) // width_us)
    cut = len(rows)
    while cut and (rows[cut - 1][0], _micros(rows[cut - 1][1]) // width_us) == last:
        cut -= 1
    return cut


def _chunks(conn: Connection | Session, stmt: Select[Any], width_us: int,
            ) -> Iterable[list[Any]]:
    """The rows of ``stmt`` (bridge, time first, in that order) in chunks of whole
    bridge-slots of ``width_us``."""
    carry: list[Any] = []
    result = conn.execute(stmt.execution_options(yield_per=_CHUNK))
    for chunk in result.partitions(_CHUNK):
        rows = carry + list(chunk)
        cut = _cut(rows, width_us)
        yield rows[:cut]
        carry = rows[cut:]
    yield carry


def rebuild_hours(conn: Connection | Session, bridge_id: str | None = None) -> int:
    """Recompute the hourly rollups of one bridge (or of all) from its stored passages
    (migration 0008); returns the number of rollup rows written."""
    scope = [] if bridge_id is None else [R.bridge_id == bridge_id]
    conn.execute(delete(passage_rollups_table).where(*scope))
    wanted = [P.bridge_id, P.passed_at, P.verdict, *(P[q] for q in QUANTITIES)]
    stmt = select(*wanted).order_by(P.bridge_id, P.passed_at)
    if bridge_id is not None:
        stmt = stmt.where(P.bridge_id == bridge_id)
    return sum(_write(conn, rows) for rows in _chunks(conn, stmt, HOUR_US))


def rebuild_days(conn: Connection | Session, bridge_id: str | None = None) -> int:
    """Recompute the daily rollups of one bridge (or of all) as the sums of its hourly
    ones (migration 0009; archived hours included); returns the number of rows written."""
    day = DAILY.table.c
    conn.execute(delete(DAILY.table).where(
        *([] if bridge_id is None else [day.bridge_id == bridge_id])))
    stmt = select(R.bridge_id, R.hour, *(R[c] for c in _VALUES)).order_by(R.bridge_id, R.hour)
    if bridge_id is not None:
        stmt = stmt.where(R.bridge_id == bridge_id)
    written = 0
    for rows in _chunks(conn, stmt, DAY_US):
        if not rows:
            continue
        bridges = [r[0] for r in rows]
        slot = np.fromiter((_micros(r[1]) // DAY_US for r in rows), np.int64, len(rows))
        starts, group = _groups(bridges, slot)
        counted = np.array([r[2:2 + len(_COUNTED)] for r in rows], np.int64)
        sums = np.add.reduceat(counted, starts, axis=0).tolist()
        maxima = np.array([[np.nan if v is None else v for v in r[2 + len(_COUNTED):-1]]
                           for r in rows], np.float64)
        with np.errstate(invalid="ignore"):
            top = np.fmax.reduceat(maxima, starts, axis=0)
        hist = parse([r[-1] for r in rows], group.tolist())
        key = (hist.group << 24) | (hist.quantity << 16) | (hist.bin - ZERO_BIN)
        entries, inverse = np.unique(key, return_inverse=True)
        counts = np.bincount(inverse, weights=hist.count).astype(np.int64)
        blobs = _blobs(entries, counts, len(starts))
        out = [{"bridge_id": bridges[first], "day": _when(int(slot[first]) * DAY_US),
                **dict(zip(_COUNTED, sums[i], strict=True)),
                **{m: None if math.isnan(x) else x
                   for m, x in zip(_MAXIMA, top[i].tolist(), strict=True)},
                "histograms": blobs[i]} for i, first in enumerate(starts.tolist())]
        conn.execute(DAILY.insert, out)
        written += len(out)
    return written


def _groups(bridges: Sequence[str], slot: NDArray[np.int64],
            ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Of key-ordered rows (their bridges and slot numbers): the first row of each
    (bridge, slot) and each row's group number."""
    new = np.r_[True, (slot[1:] != slot[:-1])
                | np.fromiter(map(str.__ne__, bridges[1:], bridges[:-1]), bool, len(slot) - 1)]
    return np.flatnonzero(new), np.cumsum(new) - 1


def _blobs(entries: NDArray[np.int64], counts: NDArray[np.int64], n_groups: int,
           ) -> list[bytes]:
    """The histogram blob of each of ``n_groups`` groups from sorted unique ``entries``
    (group << 24 | position in QUANTITIES << 16 | bin - ZERO_BIN) and their counts."""
    bounds = np.searchsorted(entries >> 24, np.arange(n_groups + 1)).tolist()
    records: dict[int, NDArray[Any]] = {}
    out = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        top = int(counts[lo:hi].max()) if hi > lo else 0
        width = 1 if top < 1 << 8 else 2 if top < 1 << 16 else 4
        if width not in records:
            records[width] = np.empty(len(entries), _RECORDS[width])
            records[width]["q"] = (entries >> 16) & 0xFF
            records[width]["k"] = (entries & 0xFFFF) + ZERO_BIN
            # (clipped: entries of groups that need a wider count are never packed here)
            records[width]["c"] = np.minimum(counts, (1 << 8 * width) - 1)
        out.append(bytes([LAYOUT_VERSION, width]) + records[width][lo:hi].tobytes())
    return out


def _bins(values: NDArray[np.float64]) -> NDArray[np.int64]:
    """:func:`bin_of` of each value (the same bins: both correct against the edge table)."""
    positive = values > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        raw = np.ceil(np.log(np.where(positive, values, 1.0)) / _LOG_GAMMA)
    k = np.clip(raw, _LOWEST, _HIGHEST).astype(np.int64)
    k += values > _EDGES[k - ZERO_BIN]
    k -= values <= _EDGES[k - 1 - ZERO_BIN]
    k[~positive] = ZERO_BIN
    return k


def _write(conn: Connection | Session, rows: Sequence[Sequence[Any]]) -> int:
    """Insert the hourly rollups of passage ``rows`` (bridge_id, passed_at, verdict, then
    the QUANTITIES; sorted by bridge and time), reduced in numpy: the rows :func:`hours`
    gives, some ten times faster for many rows."""
    if not rows:
        return 0
    bridges = [r[0] for r in rows]
    hour = np.fromiter((_micros(r[1]) // HOUR_US for r in rows), np.int64, len(rows))
    starts, group = _groups(bridges, hour)
    values = np.array([[np.nan if v is None else v for v in r[3:]] for r in rows], np.float64)
    present = ~np.isnan(values)
    n_q = np.add.reduceat(present.astype(np.int64), starts, axis=0).tolist()
    with np.errstate(invalid="ignore"):
        top_q = np.fmax.reduceat(values, starts, axis=0)
    max_q = [[None if math.isnan(x) else x for x in row] for row in top_q.tolist()]
    verdicts = np.zeros((len(starts), len(VERDICTS)), np.int64)
    np.add.at(verdicts, (group, np.array([_VERDICT_INDEX[r[2]] for r in rows], np.int64)), 1)
    row_of, quantity = np.nonzero(present)
    key = (group[row_of] << 24) | (quantity.astype(np.int64) << 16) | (
        _bins(values[row_of, quantity]) - ZERO_BIN)
    entries, counts = np.unique(key, return_counts=True)
    blobs = _blobs(entries, counts, len(starts))
    out = []
    for i, first in enumerate(starts.tolist()):
        out.append({"bridge_id": bridges[first], "hour": _when(int(hour[first]) * HOUR_US),
                    "passages": int(verdicts[i].sum()),
                    **{f"n_{v}": int(verdicts[i, j]) for j, v in enumerate(VERDICTS)},
                    **{n: n_q[i][j] for j, (_, n, _) in enumerate(_QUANTITY_COLUMNS)},
                    **{m: max_q[i][j] for j, (_, _, m) in enumerate(_QUANTITY_COLUMNS)},
                    "histograms": blobs[i]})
    conn.execute(HOURLY.insert, out)
    return len(out)


def stored(conn: Connection | Session, bridge_id: str | None = None,
           level: Level = HOURLY) -> list[dict[str, Any]]:
    """The rollup rows of a level (of one bridge, or all) in key order, as mappings."""
    stmt = select(level.table).order_by(level.table.c.bridge_id, level.key)
    if bridge_id is not None:
        stmt = stmt.where(level.table.c.bridge_id == bridge_id)
    return [dict(r._mapping) for r in conn.execute(stmt)]
