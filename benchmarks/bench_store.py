"""Passage store at the scale of a railway line (issue 14): bytes per passage, listing and
summary latency, and ingest latency on a bulk-loaded database (SQLite and PostgreSQL).

1. **Real answers.** A few thousand passages (random inputs in the model's validated domain,
   a client_passage_id each, a quarter with measured responses) are evaluated through
   ``POST /v1/passages/batch`` (TestClient, temporary SQLite, the shipped model) in four
   sets: the paper's limits; a tighter car-body vertical limit (0.9 m/s^2, warnings and
   fails); tighter wheel-unloading and lateral limits (other governing criteria); speeds above
   the validated range (verdict ``unknown``).
2. **Synthesis.** Each answer is encoded once by ``app.passage_codec.encode``; the N stored
   rows copy one of them (94 % / 3 % / 2.7 % / 0.3 % from the four sets) with a new id,
   bridge, passed_at, created_at (passed_at + 2 s), client_passage_id (90 % of the rows; a
   random 32-byte request hash with it) - columns the codec keeps outside the packed detail,
   so every row decodes to a valid answer (checked on a sample). The passages are spread
   evenly over 365 days, ``--per-day`` a bridge, round-robin over ``N / (per_day * 365)``
   bridges ``line-001``... (copies of the default bridge's row), in time order (seq follows
   passed_at as with live ingest).
3. **Load.** Into a database migrated and initialised by the service itself (lifespan), with
   the passages table's indexes dropped during the load and re-created from their own
   definitions afterwards: SQLite ``executemany`` in 100,000-row transactions with
   ``PRAGMA synchronous=OFF`` for the load only; PostgreSQL ``COPY`` (psycopg, text) of every
   row (``--pg-load copy``) or, for sizes Python cannot make in time, ``COPY`` of the encoded
   templates and ``INSERT ... SELECT`` in PostgreSQL (``--pg-load sql``, see
   :func:`load_postgres`); then ``VACUUM ANALYZE`` (SQLite ``ANALYZE``), and the hourly
   and daily rollups the summary reads are built from the loaded rows
   (``app.passage_rollup.rebuild``: the load bypasses the writer that keeps them). The rows
   are checked to decode through ``app.passage_store.answers``.
4. **Measure** through a real uvicorn (``python -m app.cli serve``, keep-alive HTTP/1.1 from
   this process): every listing filter (100-row pages, ``--reps`` repetitions after 2 warm-up
   requests), 20 consecutive cursor pages, the summary (day over 365 days, month over the
   year, hour over a week), then single-passage POSTs at a steady 100 req/s for
   ``--ingest-s`` seconds; afterwards, in this process, the SQL / decoding / JSON parts of
   each page, the summary's statements, and each listing's plan (``EXPLAIN QUERY PLAN`` /
   ``EXPLAIN ANALYZE``; in full for the summaries that miss their target).

Prints a markdown section per backend; ``--write`` replaces the "## Passage store (issue 14):
<backend>" sections of docs/benchmarks.md. Defaults are small (``make bench``); the issue's
sizes: ``--sqlite-rows 1000000 --pg-rows 10000000 --pg-load sql --ingest-s 30``.
"""

from __future__ import annotations

import argparse
import asyncio
import http.client
import json
import math
import os
import platform
import random
import shutil
import signal
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any
from urllib.parse import urlencode

from bench_service import REPO, Conn, free_port, models_source
from bench_workers import Postgres, serve
from report import replace_section

sys.path.insert(0, str(REPO))

HEADING = "## Passage store (issue 14)"
ADMIN_KEY = "bench-store-admin-key-0123456789abcdef"
#: Start of the synthetic year (UTC) and its length.
YEAR_START = datetime(2025, 1, 1, tzinfo=UTC)
YEAR = timedelta(days=365)
MID = YEAR_START + timedelta(days=182)
LIST_TARGET_MS = 20.0
SUMMARY_TARGET_MS = 200.0
INGEST_TARGET_MS = 5.0


# --- 1. real answers ---------------------------------------------------------------------

def _request(rng: random.Random, i: int, tag: str, speed: tuple[float, float]) -> dict[str, Any]:
    req: dict[str, Any] = {
        "bridge_id": "paper-23m",
        "speed_kmh": rng.uniform(*speed),
        "carbody_mass_kg": rng.uniform(38_000, 50_000),
        "elastic_modulus_pa": rng.uniform(27e9, 42e9),
        "damping_ratio": rng.uniform(0.01, 0.035),
        "client_passage_id": f"tpl-{tag}-{i}",
    }
    return req


def real_answers(work: Path, models: Path, n: int) -> list[list[tuple[dict[str, Any], str]]]:
    """Answers of ``n`` real passages in four sets (see the module docstring), each with the
    sha256 of its request."""
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.schemas.passages import PassageIn
    from app.services.passages import request_hash
    from app.settings import Settings

    settings = Settings(database_url=f"sqlite:///{work / 'templates.db'}", models_dir=models,
                        retrained_models_dir=work / "retrained", admin_api_key=ADMIN_KEY)
    rng = random.Random(14)
    admin = {"X-API-Key": ADMIN_KEY}
    sets = [  # (tag, share of n, limits patch, speed range km/h)
        ("paper", 0.70, None, (200.0, 380.0)),
        ("vert", 0.12, {"carbody_vertical_acceleration_m_s2": 0.9}, (200.0, 380.0)),
        ("lat", 0.12, {"carbody_vertical_acceleration_m_s2": 1.3, "wheel_unloading_rate": 0.4,
                       "carbody_lateral_acceleration_m_s2": 0.45}, (200.0, 380.0)),
        ("out", 0.06, {"wheel_unloading_rate": 0.6, "carbody_lateral_acceleration_m_s2": 1.0},
         (381.0, 420.0)),
    ]
    out: list[list[tuple[dict[str, Any], str]]] = []
    with TestClient(create_app(settings)) as client:
        for tag, share, limits, speed in sets:
            if limits:
                r = client.patch("/v1/bridges/paper-23m", json={"limits": limits}, headers=admin)
                r.raise_for_status()
            reqs = [_request(rng, i, tag, speed) for i in range(max(10, int(share * n)))]
            for req in reqs[::4]:  # a quarter with measured responses
                req["measured"] = {"max_midspan_displacement_m": rng.uniform(4e-4, 9e-4),
                                   "max_deck_acceleration_m_s2": rng.uniform(0.5, 2.0)}
            answers: list[tuple[dict[str, Any], str]] = []
            for start in range(0, len(reqs), 500):
                chunk = reqs[start:start + 500]
                r = client.post("/v1/passages/batch", json={"passages": chunk}, headers=admin)
                r.raise_for_status()
                answers += [(a, request_hash(PassageIn.model_validate(q)))
                            for a, q in zip(r.json()["passages"], chunk, strict=True)]
            out.append(answers)
    return out


# --- 2. synthesis ------------------------------------------------------------------------

class Synthesis:
    """Rows of ``n`` passages over ``bridges`` bridges, built from encoded real answers."""

    def __init__(self, sets: list[list[tuple[dict[str, Any], str]]], n: int, per_day: int,
                 weights: tuple[float, ...] = (0.94, 0.03, 0.027, 0.003)) -> None:
        from app.orm import passages_table
        from app.passage_codec import encode

        self.columns = [c.name for c in passages_table.columns if c.name != "seq"]
        self.n = n
        self.n_bridges = max(1, math.ceil(n / (per_day * 365)))
        self.bridges = [f"line-{b + 1:03d}" for b in range(self.n_bridges)]
        self.contexts: dict[int, dict[str, Any]] = {}
        self.templates: list[list[tuple[dict[str, Any], list[Any]]]] = []
        for answers in sets:
            encoded = []
            for answer, sha in answers:
                t = datetime.fromisoformat(answer["passed_at"])
                row, cid, body = encode(answer, t, datetime.fromisoformat(answer["created_at"]),
                                        sha)
                self.contexts[cid] = body
                encoded.append((answer, [row[c] for c in self.columns]))
            self.templates.append(encoded)
        self.cum = [sum(weights[:i + 1]) for i in range(len(weights))]
        self.at = {c: self.columns.index(c) for c in (
            "id", "bridge_id", "passed_at", "created_at", "client_passage_id", "request_sha256")}

    def rows(self, seed: int = 0) -> Iterator[tuple[list[Any], dict[str, Any]]]:
        """(row values in :attr:`columns` order, template answer) of every passage in time
        order; passed_at/created_at as aware datetimes."""
        rng = random.Random(seed)
        step = YEAR / self.n
        at = self.at
        for k in range(self.n):
            u = rng.random()
            s = next((i for i, c in enumerate(self.cum) if u < c), 0)
            pool = self.templates[s]
            answer, values = pool[rng.randrange(len(pool))]
            row = values[:]
            bridge = self.bridges[k % self.n_bridges]
            passed = YEAR_START + k * step + rng.random() * step * 0.5
            row[at["id"]] = uuid.uuid4().hex
            row[at["bridge_id"]] = bridge
            row[at["passed_at"]] = passed
            row[at["created_at"]] = passed + timedelta(seconds=2)
            if rng.random() < 0.9:
                row[at["client_passage_id"]] = f"G{k % 9000:04d}-{passed:%Y%m%dT%H%M%S}-{bridge}"
                row[at["request_sha256"]] = rng.randbytes(32)
            else:
                row[at["client_passage_id"]] = None
                row[at["request_sha256"]] = None
            yield row, answer

    def check(self, n: int = 200) -> None:
        """Decode the first ``n`` synthetic rows and compare with their template answer with
        the changed fields.

        Raises
        ------
        AssertionError
            A synthetic row does not decode to the expected answer (byte for byte).
        """
        from app.passage_codec import answer_json, decode

        for (row, answer), _ in zip(self.rows(), range(n), strict=False):
            mapping = dict(zip(self.columns, row, strict=True))
            got = decode(mapping, self.contexts[mapping["context_id"]])
            want = {**answer, "id": mapping["id"], "bridge_id": mapping["bridge_id"],
                    "client_passage_id": mapping["client_passage_id"],
                    "passed_at": got["passed_at"], "created_at": got["created_at"]}
            assert answer_json(got) == answer_json(want), mapping["id"]
            assert datetime.fromisoformat(got["passed_at"]) == mapping["passed_at"]


# --- 3. load -----------------------------------------------------------------------------

def initialise(url: str, models: Path, work: Path, bridges: list[str]) -> None:
    """Migrate ``url`` and let the service initialise it (default bridge, model), then add
    ``bridges`` as copies of the default bridge's row."""
    from fastapi.testclient import TestClient
    from sqlalchemy import create_engine, insert, select

    from app.main import create_app
    from app.orm import BridgeRow
    from app.settings import Settings

    settings = Settings(database_url=url, models_dir=models,
                        retrained_models_dir=work / "retrained")
    with TestClient(create_app(settings)):
        pass
    engine = create_engine(url)
    with engine.begin() as conn:
        base = dict(conn.execute(select(BridgeRow.__table__)).mappings().one())
        conn.execute(insert(BridgeRow.__table__), [
            {**base, "id": b, "name": f"Line span {b}", "active_model_version": None}
            for b in bridges])
    engine.dispose()


def store_contexts(url: str, bodies: dict[int, dict[str, Any]]) -> None:
    from sqlalchemy import create_engine

    from app.passage_store import insert_contexts

    engine = create_engine(url)
    with engine.begin() as conn:
        insert_contexts(conn, bodies)
    engine.dispose()


def load_sqlite(path: Path, synth: Synthesis) -> dict[str, float]:
    """Bulk-load the synthetic rows; returns seconds per phase."""
    from app.orm import EPOCH, MICROSECOND

    con = sqlite3.connect(path, isolation_level=None)
    con.execute("PRAGMA synchronous=OFF")  # the load only; the service sets its own
    indexes = [r[0] for r in con.execute(
        "SELECT sql FROM sqlite_master WHERE type='index' AND tbl_name='passages' "
        "AND sql IS NOT NULL")]
    for name, in list(con.execute("SELECT name FROM sqlite_master WHERE type='index' AND "
                                  "tbl_name='passages' AND sql IS NOT NULL")):
        con.execute(f"DROP INDEX {name}")
    cols = synth.columns
    sql = f"INSERT INTO passages ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})"
    t_at = [synth.at["passed_at"], synth.at["created_at"]]
    bools = [cols.index("in_domain"), cols.index("monitored")]
    t0 = time.perf_counter()
    batch: list[list[Any]] = []

    def flush() -> None:
        con.execute("BEGIN")
        con.executemany(sql, batch)
        con.execute("COMMIT")
        batch.clear()

    for row, _ in synth.rows():
        for i in t_at:
            row[i] = (row[i] - EPOCH) // MICROSECOND
        for i in bools:
            row[i] = int(row[i])
        batch.append(row)
        if len(batch) == 100_000:
            flush()
    if batch:
        flush()
    t1 = time.perf_counter()
    for statement in indexes:
        con.execute(statement)
    t2 = time.perf_counter()
    con.execute("ANALYZE")
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    t3 = time.perf_counter()
    con.close()
    return {"insert_s": t1 - t0, "index_s": t2 - t1, "analyze_s": t3 - t2}


def _libpq(url: str) -> str:
    return url.replace("postgresql+psycopg://", "postgresql://")


def load_postgres(url: str, synth: Synthesis, how: str) -> dict[str, float]:
    """Bulk-load the synthetic rows into PostgreSQL; returns seconds per phase.

    ``how`` = ``copy``: every row made in Python (:meth:`Synthesis.rows`) and COPYed;
    ``sql``: the encoded template rows COPYed into a temporary table, the N rows made from
    them inside PostgreSQL by ``INSERT ... SELECT`` over ``generate_series`` in 1,000,000-row
    transactions (the same columns replaced as in :meth:`Synthesis.rows`: a random 32-hex id,
    the bridge round-robin, evenly spread passed_at with jitter, created_at 2 s later, a
    client_passage_id and sha256 for 90 %), for sizes where Python would take too long.
    """
    import psycopg

    with psycopg.connect(_libpq(url), autocommit=True) as con:
        indexes = con.execute(
            "SELECT indexname, indexdef FROM pg_indexes WHERE tablename = 'passages' "
            "AND indexname NOT IN (SELECT conname FROM pg_constraint)").fetchall()
        for name, _ in indexes:
            con.execute(f"DROP INDEX {name}")
        cols = ", ".join(synth.columns)
        t0 = time.perf_counter()
        if how == "copy":
            with con.transaction(), con.cursor() as cur, \
                    cur.copy(f"COPY passages ({cols}) FROM STDIN") as copy:
                for row, _ in synth.rows():
                    copy.write_row(row)
        else:
            _insert_select(con, synth)
        t1 = time.perf_counter()
        con.execute("SET maintenance_work_mem = '1GB'")
        for _, definition in indexes:
            con.execute(definition)
        t2 = time.perf_counter()
        con.execute("VACUUM ANALYZE passages")
        con.execute("ANALYZE")
        t3 = time.perf_counter()
    return {"insert_s": t1 - t0, "index_s": t2 - t1, "analyze_s": t3 - t2}


def _insert_select(con: Any, synth: Synthesis) -> None:
    """The ``sql`` way of :func:`load_postgres`."""
    cols = ", ".join(synth.columns)
    con.execute("CREATE TEMP TABLE tpl AS SELECT * FROM passages WITH NO DATA")
    con.execute("ALTER TABLE tpl DROP COLUMN seq, ADD COLUMN s int, ADD COLUMN k int")
    with con.transaction(), con.cursor() as cur, \
            cur.copy(f"COPY tpl ({cols}, s, k) FROM STDIN") as copy:
        for s, pool in enumerate(synth.templates):
            for k, (_, values) in enumerate(pool):
                copy.write_row([*values, s, k])
    con.execute("CREATE INDEX ON tpl (s, k)")
    con.execute("ANALYZE tpl")
    sizes = ", ".join(str(len(p)) for p in synth.templates)
    pick = " ".join(f"WHEN u < {c!r} THEN {i}" for i, c in enumerate(synth.cum[:-1]))
    replaced = {"id", "bridge_id", "passed_at", "created_at", "client_passage_id",
                "request_sha256"}
    kept = ", ".join(f"t.{c}" for c in synth.columns if c not in replaced)
    step_us = YEAR / synth.n / timedelta(microseconds=1)
    start = YEAR_START.isoformat()
    sql = f"""
        INSERT INTO passages (id, bridge_id, passed_at, created_at, client_passage_id,
                              request_sha256, {', '.join(c for c in synth.columns
                                                         if c not in replaced)})
        SELECT g.id, g.bridge, g.passed, g.passed + interval '2 seconds',
               CASE WHEN g.r < 0.9 THEN format('G%%s-%%s-%%s', lpad(mod(g.n, 9000)::text, 4, '0'),
                    to_char(g.passed AT TIME ZONE 'UTC', 'YYYYMMDD"T"HH24MISS'), g.bridge)
               END,
               CASE WHEN g.r < 0.9 THEN sha256(g.id::bytea) END,
               {kept}
        FROM (SELECT n, md5(n::text || random()::text) AS id,
                     'line-' || lpad((mod(n, {synth.n_bridges}) + 1)::text, 3, '0') AS bridge,
                     timestamptz '{start}' + (n * {step_us!r} + random() * {step_us!r} * 0.5)
                         * interval '1 microsecond' AS passed,
                     s, floor(random() * (ARRAY[{sizes}])[s + 1])::int AS k, random() AS r
              FROM (SELECT n, CASE {pick} ELSE {len(synth.cum) - 1} END AS s
                    FROM (SELECT n, random() AS u
                          FROM generate_series(%s::bigint, %s::bigint) AS n) a) b
              ) g
        JOIN tpl t ON t.s = g.s AND t.k = g.k
        ORDER BY g.n"""
    for lo in range(0, synth.n, 1_000_000):
        hi = min(synth.n, lo + 1_000_000) - 1
        con.execute(sql, (lo, hi))
        print(f"  rows {lo:,}..{hi:,} made", flush=True)
    con.execute("DROP TABLE tpl")


def check_stored(url: str, n: int = 500) -> None:
    """Decode ``n`` stored rows from the middle of the table through the service's code.

    Raises
    ------
    AssertionError
        A row decodes to an answer of another passage or bridge.
    """
    from sqlalchemy import create_engine, func, select

    from app.orm import passages_table
    from app.passage_store import answers

    engine = create_engine(url)
    with engine.connect() as conn:
        middle = conn.execute(select(func.max(passages_table.c.seq))).scalar_one() // 2
        rows = list(conn.execute(select(passages_table).where(passages_table.c.seq > middle)
                                 .order_by(passages_table.c.seq).limit(n)))
        for row, answer in zip(rows, answers(conn, rows), strict=True):
            assert (answer["id"], answer["bridge_id"]) == (row.id, row.bridge_id), row.id
            assert answer["client_passage_id"] == row.client_passage_id, row.id
    engine.dispose()


def build_rollups(url: str) -> float:
    """Fill the hourly and daily rollups from the bulk-loaded passages (the load bypasses
    the writer that keeps them): app.passage_rollup.rebuild in one transaction, then the
    tables analysed
    (SQLite: and the WAL checkpointed into the file); returns seconds."""
    from sqlalchemy import create_engine

    from app.passage_rollup import rebuild

    engine = create_engine(url)
    t = time.perf_counter()
    with engine.begin() as conn:
        rebuild(conn)
    with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        if engine.dialect.name == "sqlite":
            conn.exec_driver_sql("ANALYZE passage_rollups")
            conn.exec_driver_sql("ANALYZE passage_rollups_daily")
            conn.exec_driver_sql("PRAGMA wal_checkpoint(TRUNCATE)")
        else:
            conn.exec_driver_sql("VACUUM ANALYZE passage_rollups, passage_rollups_daily")
    seconds = time.perf_counter() - t
    engine.dispose()
    return seconds


def sizes_sqlite(path: Path, rows: int) -> dict[str, Any]:
    """File bytes per passage and the split by table and index (dbstat)."""
    con = sqlite3.connect(path)
    split: dict[str, int] = {}
    try:
        split = dict(con.execute("SELECT name, SUM(pgsize) FROM dbstat GROUP BY name"))
    except sqlite3.OperationalError:  # no dbstat in this SQLite build
        pass
    free = con.execute("PRAGMA freelist_count").fetchone()[0]
    if free:  # pages of dropped objects, counted in the file size until a VACUUM
        split["free pages (freelist)"] = free * con.execute("PRAGMA page_size").fetchone()[0]
    con.close()
    size = path.stat().st_size
    return {"total": size, "per_row": size / rows, "split": split,
            "rollup_per_row": (split.get("passage_rollups", 0)
                               + split.get("passage_rollups_daily", 0)) / rows}


def sizes_postgres(url: str, rows: int) -> dict[str, Any]:
    import psycopg

    with psycopg.connect(_libpq(url)) as con:
        heap, toast_etc, indexes, total, contexts, rollups = con.execute(
            "SELECT pg_relation_size('passages'), pg_table_size('passages') - "
            "pg_relation_size('passages'), pg_indexes_size('passages'), "
            "pg_total_relation_size('passages'), pg_total_relation_size('passage_contexts'), "
            "pg_total_relation_size('passage_rollups') "
            "+ pg_total_relation_size('passage_rollups_daily')"
        ).fetchone()
        split = dict(con.execute(
            "SELECT indexrelname, pg_relation_size(indexrelid) FROM pg_stat_user_indexes "
            "WHERE relname = 'passages'").fetchall())
        db = con.execute("SELECT pg_database_size(current_database())").fetchone()[0]
    split = {"passages (heap)": heap, "passages (toast, fsm, vm)": toast_etc, **split,
             "passage_contexts": contexts, "passage_rollups and _daily (with their keys)": rollups}
    whole = total + contexts + rollups
    return {"total": whole, "per_row": whole / rows, "split": split, "indexes": indexes,
            "table": heap + toast_etc, "database": db, "rollup_per_row": rollups / rows}


# --- 4. measure --------------------------------------------------------------------------

def _iso(t: datetime) -> str:
    return t.strftime("%Y-%m-%dT%H:%M:%SZ")


def listing_cases(bridge: str) -> list[tuple[str, dict[str, Any]]]:
    """(label, query parameters) of every listing filter measured."""
    day, week, month = (MID + timedelta(days=d) for d in (1, 7, 30))
    return [
        ("no filter", {}),
        ("bridge_id", {"bridge_id": bridge}),
        ("since/until: a day", {"since": MID, "until": day}),
        ("since/until: a week", {"since": MID, "until": week}),
        ("since/until: a month", {"since": MID, "until": month}),
        ("since only (middle)", {"since": MID}),
        ("verdict=pass", {"verdict": "pass"}),
        ("verdict=warning", {"verdict": "warning"}),
        ("verdict=fail", {"verdict": "fail"}),
        ("verdict=unknown", {"verdict": "unknown"}),
        ("governing=carbody vertical", {
            "governing_criterion": "max_carbody_vertical_acceleration_m_s2"}),
        ("governing=carbody lateral", {
            "governing_criterion": "max_carbody_lateral_acceleration_m_s2"}),
        ("governing=wheel unloading", {"governing_criterion": "max_wheel_unloading_rate"}),
        ("governing=derailment (none stored)", {
            "governing_criterion": "max_derailment_coefficient"}),
        ("bridge + verdict=warning", {"bridge_id": bridge, "verdict": "warning"}),
        ("bridge + verdict=fail", {"bridge_id": bridge, "verdict": "fail"}),
        ("bridge + governing=lateral", {
            "bridge_id": bridge, "governing_criterion": "max_carbody_lateral_acceleration_m_s2"}),
        ("bridge + since/until: a week", {"bridge_id": bridge, "since": MID, "until": week}),
        ("bridge + since/until: a month", {"bridge_id": bridge, "since": MID, "until": month}),
        ("order=desc", {"order": "desc"}),
        ("bridge + order=desc", {"bridge_id": bridge, "order": "desc"}),
        ("verdict=fail + order=desc", {"verdict": "fail", "order": "desc"}),
        ("since/until a week + order=desc", {"since": MID, "until": week, "order": "desc"}),
    ]


def _query(params: dict[str, Any]) -> str:
    return urlencode({k: _iso(v) if isinstance(v, datetime) else v for k, v in params.items()})


class Client:
    """Keep-alive HTTP/1.1 GETs against the server, timed on the client clock (ms)."""

    def __init__(self, port: int) -> None:
        self.conn = http.client.HTTPConnection("127.0.0.1", port, timeout=600)

    def get(self, path: str) -> tuple[float, dict[str, Any]]:
        t = time.perf_counter()
        self.conn.request("GET", path)
        resp = self.conn.getresponse()
        body = resp.read()
        ms = (time.perf_counter() - t) * 1e3
        if resp.status != 200:
            raise RuntimeError(f"GET {path}: {resp.status} {body[:300]!r}")
        return ms, json.loads(body)

    def timed(self, path: str, reps: int, budget_s: float = 60.0
              ) -> tuple[list[float], dict[str, Any]]:
        """``reps`` timed requests after 2 warm-up ones (1 if it takes over a second), fewer
        (at least 5) once ``budget_s`` is spent."""
        ms, body = self.get(path)
        if ms < 1000:
            _, body = self.get(path)
        times: list[float] = []
        t0 = time.perf_counter()
        while len(times) < reps and (len(times) < 5 or time.perf_counter() - t0 < budget_s):
            times.append(self.get(path)[0])
        return times, body


def _pct(values: list[float]) -> tuple[float, float]:
    """(p50, p95) of ``values`` (nearest rank for p95)."""
    ranked = sorted(values)
    return statistics.median(ranked), ranked[math.ceil(0.95 * len(ranked)) - 1]


def measure_reads(port: int, bridge: str, reps: int, seq0: int) -> dict[str, Any]:
    """Listing pages, cursor walks and summaries; ``seq0`` is a storage seq in the middle of
    the data (the walks in storage order start after it)."""
    from app.schemas.passages import encode_cursor

    client = Client(port)
    lists = []
    for label, params in listing_cases(bridge):
        times, body = client.timed(f"/v1/passages?{_query({**params, 'limit': 100})}", reps)
        lists.append({"label": label, "params": params, "times": times,
                      "rows": len(body["items"])})
    # 20 consecutive pages following next_cursor, repeated reps // 5 times
    cursor_cases = []
    for label, params, limit, first in (
            ("cursor: 20 pages of 100 (no filter, from the middle)", {}, 100,
             encode_cursor(seq0)),
            ("cursor: 20 pages of 100 (bridge_id, from the middle)", {"bridge_id": bridge}, 100,
             encode_cursor(seq0)),
            ("cursor: 20 pages of 100 (since = middle)", {"since": MID}, 100, None),
            ("cursor: 20 pages of 100 (verdict=warning)", {"verdict": "warning"}, 100, None),
            ("cursor: 20 pages of 1000 (no filter, from the middle)", {}, 1000,
             encode_cursor(seq0))):
        times = []
        walks = []
        for _ in range(max(1, reps // 5) if limit <= 100 else 1):
            cursor = first
            t_walk = 0.0
            for _ in range(20):
                query = {**params, "limit": limit, **({"cursor": cursor} if cursor else {})}
                ms, body = client.get(f"/v1/passages?{_query(query)}")
                times.append(ms)
                t_walk += ms
                cursor = body["next_cursor"]
                if cursor is None:
                    break
            walks.append(t_walk)
        cursor_cases.append({"label": label, "params": {**params, "cursor": first},
                             "times": times, "walk_ms": statistics.median(walks),
                             "limit": limit})
    summaries = []
    for label, query in (
            ("bucket=day over 365 days", {"since": YEAR_START, "until": YEAR_START + YEAR,
                                          "bucket": "day"}),
            ("bucket=month over 365 days", {"since": YEAR_START, "until": YEAR_START + YEAR,
                                            "bucket": "month"}),
            ("bucket=hour over a week", {"since": MID, "until": MID + timedelta(days=7),
                                         "bucket": "hour"})):
        times, body = client.timed(f"/v1/bridges/{bridge}/summary?{_query(query)}", reps)
        summaries.append({"label": label, "params": query, "times": times,
                          "buckets": len(body["buckets"]),
                          "passages": sum(b["passages"] for b in body["buckets"])})
    client.conn.close()
    return {"lists": lists, "cursors": cursor_cases, "summaries": summaries}


async def steady(port: int, rate: float, seconds: float) -> dict[str, float]:
    """Open-loop single-passage POSTs at ``rate`` req/s; latency percentiles in ms."""
    pool: asyncio.Queue[Conn] = asyncio.Queue()
    for _ in range(16):
        pool.put_nowait(await Conn.open(port))
    lat: list[float] = []
    errors = 0
    rng = random.Random(5)
    run = uuid.uuid4().hex[:8]

    async def one(i: int) -> None:
        nonlocal errors
        body = json.dumps({"bridge_id": "paper-23m", "speed_kmh": rng.uniform(200, 380),
                           "client_passage_id": f"ingest-{run}-{i}"}).encode()
        conn = await pool.get()
        t = time.perf_counter()
        status, _ = await conn.post("/v1/passages", body)
        lat.append((time.perf_counter() - t) * 1e3)
        errors += status != 201
        pool.put_nowait(conn)

    n = int(rate * seconds)
    t0 = time.perf_counter()
    tasks = []
    for i in range(n):
        delay = t0 + i / rate - time.perf_counter()
        if delay > 0:
            await asyncio.sleep(delay)
        tasks.append(asyncio.create_task(one(i)))
    await asyncio.gather(*tasks)
    while not pool.empty():
        pool.get_nowait().close()
    q = statistics.quantiles(lat, n=100)
    return {"n": n, "p50": statistics.median(lat), "p95": q[94], "p99": q[98],
            "errors": errors}


def python_speed_ms() -> float:
    """Milliseconds of a 10^6-iteration Python loop (a yardstick of the machine's speed at
    the time; a few tens of ms on a desktop of the 2020s)."""
    t = time.perf_counter()
    total = 0
    for i in range(1_000_000):
        total += i
    return (time.perf_counter() - t) * 1e3


def in_process(url: str, cases: list[dict[str, Any]], reps: int = 5) -> None:
    """Add to each listing case the medians (ms) of the service's parts of one page, run in
    this process on a quiet server: the SQL (execute and fetch 101 rows), the answers'
    decoding (app.passage_store.answers) and the JSON encoding of the page (orjson, as the
    server: app.passage_codec.page_json)."""
    from sqlalchemy import create_engine
    from sqlalchemy.orm import Session

    from app import passage_store as store
    from app.passage_codec import page_json
    from app.schemas.passages import decode_cursor

    engine = create_engine(url)
    with Session(engine) as session:
        for case in cases:
            p = case["params"]
            order = p.get("order", "asc")
            limit = case.get("limit", 100)
            stmt = store.listing(p.get("bridge_id"), p.get("since"), p.get("until"),
                                 p.get("verdict"), p.get("governing_criterion"), order)
            cursor = p.get("cursor")
            stmt = stmt.where(store.after(order, decode_cursor(cursor) if cursor else None))
            parts: list[tuple[float, float, float]] = []
            for _ in range(reps + 1):
                t0 = time.perf_counter()
                rows = list(session.execute(stmt.limit(limit + 1)))
                t1 = time.perf_counter()
                answers = store.answers(session, rows[:limit])
                t2 = time.perf_counter()
                page_json({"items": answers, "next_cursor": None})
                t3 = time.perf_counter()
                parts.append(((t1 - t0) * 1e3, (t2 - t1) * 1e3, (t3 - t2) * 1e3))
            case["parts"] = tuple(statistics.median(x[i] for x in parts[1:]) for i in range(3))
    engine.dispose()


def summary_parts(url: str, bridge: str, query: dict[str, Any]) -> tuple[float, float, int]:
    """(ms of the aggregate query, ms of the rest: histograms, partial hours and p95, number
    of statements) of one summary (app.passage_store.summary_rows), in this process."""
    from sqlalchemy import create_engine, event
    from sqlalchemy.orm import Session

    from app import passage_store as store

    engine = create_engine(url)
    starts: list[float] = []

    @event.listens_for(engine, "before_cursor_execute")
    def start(*_: Any) -> None:
        starts.append(time.perf_counter())

    with Session(engine) as session:
        store.summary_rows(session, bridge, query["since"], query["until"], query["bucket"])
    starts.append(time.perf_counter())  # statements run (and are fetched) one after another
    engine.dispose()
    return (starts[1] - starts[0]) * 1e3, (starts[-1] - starts[1]) * 1e3, len(starts) - 1


def _explain(url: str, dialect: str, run: Callable[[Any], Any], first: int) -> str:
    """Plans of the first ``first`` statements on passages that ``run(session)`` executes
    (SQLite EXPLAIN QUERY PLAN, PostgreSQL EXPLAIN (ANALYZE, BUFFERS))."""
    from sqlalchemy import create_engine, event
    from sqlalchemy.orm import Session

    engine = create_engine(url)
    captured: list[tuple[str, Any]] = []

    @event.listens_for(engine, "before_cursor_execute")
    def grab(conn: Any, cursor: Any, statement: str, parameters: Any, context: Any,
             executemany: bool) -> None:
        if "FROM passage" in statement:  # passages or passage_rollups
            captured.append((statement, parameters))

    with Session(engine) as session:
        run(session)
    event.remove(engine, "before_cursor_execute", grab)
    prefix = "EXPLAIN QUERY PLAN " if dialect == "sqlite" else "EXPLAIN (ANALYZE, BUFFERS) "
    out = []
    with engine.connect() as conn:
        for statement, parameters in captured[:first]:
            rows = conn.exec_driver_sql(prefix + statement, parameters).all()
            out.append("\n".join(str(r[-1] if dialect == "sqlite" else r[0]) for r in rows))
    engine.dispose()
    return "\n--\n".join(out)


def plan(url: str, case: dict[str, Any], dialect: str) -> str:
    """Plan of the listing query of one page (``app.services.passages.page``)."""
    from app.services.passages import page

    p = case["params"]
    return _explain(url, dialect, lambda session: page(
        session, bridge_id=p.get("bridge_id"), since=p.get("since"), until=p.get("until"),
        verdict=p.get("verdict"), cursor=p.get("cursor"), limit=case.get("limit", 100),
        order=p.get("order", "asc"), governing_criterion=p.get("governing_criterion")), 1)


def summary_plan(url: str, bridge: str, since: datetime, until: datetime, bucket: str,
                 dialect: str) -> str:
    """Plans of the summary's aggregate query and its histograms' query (the rollup)."""
    from app import passage_store as store

    return _explain(url, dialect,
                    lambda session: store.summary_rows(session, bridge, since, until, bucket), 2)


# --- report ------------------------------------------------------------------------------

def _mb(n: float) -> str:
    return f"{n / 1e6:,.1f} MB"


def _verdict(ok: bool) -> str:
    return "pass" if ok else "**MISS**"


def report(backend: str, res: dict[str, Any], command: str) -> str:
    n = res["rows"]
    s = res["sizes"]
    lines = [f"{HEADING}: {backend}", "",
             f"`{command}` ({res['date']}): {n:,} passages over {res['bridges']} bridges "
             f"(line-001...), {res['per_day']} a day each over 365 days from "
             f"{_iso(YEAR_START)}, synthesised from {res['templates']:,} real answers "
             f"(see the script's docstring) and bulk-loaded in {_load_text(res['load'])}. "
             f"Verdicts stored: "
             + ", ".join(f"{k} {v:,}" for k, v in res["verdicts"].items())
             + f". {res['server']}; the client in this process, over loopback, timing each "
             f"request on its own clock (HTTP, JSON decoding of the page included); "
             f"{os.cpu_count()} cores ({platform.processor() or platform.machine()}) shared "
             f"with other work: 1/5/15-minute load {res['load_before']} before the reads, "
             f"{res['load_after']} after the ingest; a 10^6-iteration Python loop took "
             f"{res['speed'][0]:.0f} ms before the reads and {res['speed'][1]:.0f} ms after "
             f"(some 50 ms on a quiet desktop: every CPU-bound figure below scales with "
             f"it). Code: {res['revision']}. {res['stored']:,} rows stored at the "
             f"time of the size figures.", "",
             "| size | bytes | bytes per passage |", "|---|---|---|",
             f"| total ({res['size_label']}) | {_mb(s['total'])} | {s['per_row']:,.0f} |"]
    small = 0
    for name, b in sorted(s["split"].items(), key=lambda kv: -kv[1]):
        if b < 0.001 * s["total"]:
            small += b
            continue
        lines.append(f"| {name} | {_mb(b)} | {b / res['stored']:,.0f} |")
    if small:
        lines.append(f"| the other tables and indexes | {_mb(small)} | "
                     f"{small / res['stored']:,.1f} |")
    lines += ["", f"Listing pages, GET /v1/passages?...&limit=100 through uvicorn (p50 and p95 "
              f"of {res['reps']} after 2 warm-up requests; target p50 <= 20 ms), and the "
              "service's parts of the same page in this process afterwards (medians of 5: "
              "the SQL with fetching 101 rows through SQLAlchemy, decoding the answers, "
              "JSON encoding):", "",
              "| filter | rows | HTTP p50 ms | HTTP p95 ms | verdict | SQL ms | decode ms "
              "| JSON ms |", "|---|---|---|---|---|---|---|---|"]

    def parts(c: dict[str, Any]) -> str:
        return " | ".join(f"{x:.1f}" for x in c["parts"])

    for c in res["reads"]["lists"]:
        p50, p95 = _pct(c["times"])
        lines.append(f"| {c['label']} | {c['rows']} | {p50:.1f} | {p95:.1f} | "
                     f"{_verdict(p50 <= LIST_TARGET_MS)} | {parts(c)} |")
    for c in res["reads"]["cursors"]:
        p50, p95 = _pct(c["times"])
        target = LIST_TARGET_MS * c["limit"] / 100
        lines.append(f"| {c['label']}, per page ({len(c['times'])} pages); 20 pages "
                     f"{c['walk_ms']:.0f} ms | {c['limit']} | {p50:.1f} | {p95:.1f} | "
                     f"{_verdict(p50 <= target) if c['limit'] == 100 else '(issue: 2.6 s)'} "
                     f"| {parts(c)} (first page) |")
    lines += ["", "Summary, GET /v1/bridges/line-001/summary through uvicorn (p50/p95; "
              "repetitions as given, fewer than asked when a query takes over 60 s in all; "
              "target day over a year p50 <= 200 ms), and in this process "
              "(app.passage_store.summary_rows) the first aggregate query over a rollup "
              "and the rest: the histograms' query, the partial hours' passages if any, and "
              "merging the histograms into p95 in numpy:", "",
              "| query | buckets | passages | reps | HTTP p50 ms | HTTP p95 ms | verdict | "
              "aggregate ms | histograms and p95 ms (statements) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for c in res["reads"]["summaries"]:
        p50, p95 = _pct(c["times"])
        agg, pct, count = c["parts"]
        lines.append(f"| {c['label']} | {c['buckets']} | {c['passages']:,} | "
                     f"{len(c['times'])} | {p50:.0f} | {p95:.0f} | "
                     f"{_verdict(p50 <= SUMMARY_TARGET_MS)} | {agg:.0f} | {pct:.0f} "
                     f"({count}) |")
    ing = res.get("ingest")
    if ing:
        lines += ["", f"Ingest: POST /v1/passages (paper-23m, one passage each, a "
                  f"client_passage_id) at a steady 100 req/s open-loop for "
                  f"{ing['n'] / 100:.0f} s on the loaded database: p50 {ing['p50']:.2f} ms, "
                  f"p95 {ing['p95']:.2f} ms, p99 {ing['p99']:.2f} ms, {ing['errors']} errors "
                  f"({_verdict(ing['p50'] <= INGEST_TARGET_MS)}, target p50 <= 5 ms)."]
    listed = [c for c in res["reads"]["lists"] + res["reads"]["cursors"] if "plan" in c]
    lines += ["", "Plan of each listing's query (app.services.passages.page, first page; "
              "SQLite EXPLAIN QUERY PLAN, PostgreSQL EXPLAIN ANALYZE without costs):", "",
              "| filter | plan |", "|---|---|"]
    lines += [f"| {c['label']} | {compact_plan(c['plan'])} |" for c in listed]
    if res["plans"]:
        lines += ["", "Plans of the summaries that missed their target:", ""]
        for label, text in res["plans"]:
            lines += [f"- {label}:", "", "```", text, "```", ""]
    return "\n".join(lines) + "\n"


def compact_plan(text: str) -> str:
    """One line of a plan: its steps joined by "; " (PostgreSQL: without costs and buffer
    counts, with the execution time)."""
    import re

    steps = []
    for line in text.splitlines():
        line = re.sub(r"\s*\(cost=[^)]*\)", "", line).strip().removeprefix("->").strip()
        if not line or line.startswith(("Buffers:", "Planning", "Sort Method")):
            continue
        steps.append(line)
    return "; ".join(steps).replace("|", "\\|")


def _load_text(load: dict[str, float]) -> str:
    if "insert_s" not in load:  # an earlier run that recorded the total only
        return f"{load['total_s']:.0f} s (rows, indexes and analyse)"
    rollup = (f" + {load['rollup_s']:.0f} s rollups (app.passage_rollup.rebuild)"
              if "rollup_s" in load else "")
    return (f"{load['insert_s']:.0f} s + {load['index_s']:.0f} s indexes + "
            f"{load['analyze_s']:.0f} s analyse{rollup}")


def _revision() -> str:
    """The checkout's commit, and whether the app's files differ from it."""
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, text=True,
                          capture_output=True, check=False).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "app"], cwd=REPO, text=True,
                           capture_output=True, check=False).stdout.strip()
    return head + (" with uncommitted changes in app/" if dirty else "")


def _load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def run_backend(backend: str, url: str, db_path: Path | None, sets: list[list[Any]],
                args: argparse.Namespace, models: Path, work: Path, rows: int,
                sidecar: Path | None) -> dict[str, Any]:
    """Load (or reuse, when ``sidecar`` records an earlier load of the same database) and
    measure one backend; ``db_path`` is the SQLite file (None on PostgreSQL)."""
    from sqlalchemy import create_engine, text

    revision = _revision()

    synth = Synthesis(sets, rows, args.per_day)
    synth.check()
    if sidecar is not None and sidecar.exists():  # --sqlite-db or --pg-dir of an earlier run
        load = json.loads(sidecar.read_text())
        print(f"[{backend}] reusing {url} (loaded earlier)", flush=True)
    else:
        initialise(url, models, work, synth.bridges)
        store_contexts(url, synth.contexts)
        t = time.perf_counter()
        load = (load_sqlite(db_path, synth) if db_path is not None
                    else load_postgres(url, synth, args.pg_load))
        print(f"[{backend}] loaded {rows:,} rows in {time.perf_counter() - t:.0f} s", flush=True)
        load["rollup_s"] = build_rollups(url)
        print(f"[{backend}] rollups built in {load['rollup_s']:.1f} s", flush=True)
        load["templates"] = sum(len(s) for s in sets)
        if sidecar is not None:
            sidecar.write_text(json.dumps(load))
    check_stored(url)
    engine = create_engine(url)
    with engine.connect() as conn:
        stored = conn.execute(text("SELECT count(*) FROM passages")).scalar_one()
        verdicts = dict(conn.execute(text(
            "SELECT verdict, count(*) FROM passages GROUP BY verdict ORDER BY 2 DESC")).all())
    engine.dispose()
    sizes = (sizes_sqlite(db_path, stored) if db_path is not None
             else sizes_postgres(url, stored))
    print(f"[{backend}] {stored:,} rows, {sizes['per_row']:.0f} bytes each, of which the "
          f"rollups {sizes['rollup_per_row']:.1f}", flush=True)
    engine = create_engine(url)
    with engine.connect() as conn:
        seq0 = conn.execute(text("SELECT min(seq) FROM passages WHERE bridge_id = :b"),
                            {"b": synth.bridges[0]}).scalar_one() + rows // 2
    engine.dispose()
    port = free_port()
    proc = serve(url, models, port, 1)
    try:
        load_before = _load()
        speed = [python_speed_ms()]
        reads = measure_reads(port, synth.bridges[0], args.reps, seq0)
        print(f"[{backend}] reads done", flush=True)
        ingest = asyncio.run(steady(port, 100.0, args.ingest_s)) if args.ingest_s > 0 else None
        load_after = _load()
        speed.append(python_speed_ms())
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
    in_process(url, reads["lists"] + reads["cursors"])
    for c in reads["summaries"]:
        c["parts"] = summary_parts(url, synth.bridges[0], c["params"])
    dialect = "sqlite" if db_path is not None else "postgresql"
    plans = []
    for c in reads["lists"] + reads["cursors"]:
        if c.get("limit", 100) == 100:
            c["plan"] = plan(url, c, dialect)
    for c in reads["summaries"]:
        if _pct(c["times"])[0] > SUMMARY_TARGET_MS:
            q = c["params"]
            plans.append((f"summary {c['label']}", summary_plan(
                url, synth.bridges[0], q["since"], q["until"], q["bucket"], dialect)))
    server = ("uvicorn (`python -m app.cli serve`, one worker) on SQLite (WAL, "
              "synchronous=FULL, group commit)" if db_path is not None else
              "uvicorn (`python -m app.cli serve`, one worker) on PostgreSQL 16 (pgserver, "
              "local socket, default settings: shared_buffers 128 MB)")
    return {"rows": rows, "bridges": synth.n_bridges, "per_day": args.per_day,
            "templates": load.get("templates", sum(len(s) for s in sets)), "load": load,
            "sizes": sizes,
            "size_label": "file / rows" if db_path is not None else
            "pg_total_relation_size(passages) + passage_contexts + passage_rollups(_daily)",
            "verdicts": verdicts, "reads": reads, "ingest": ingest, "plans": plans,
            "reps": args.reps, "server": server, "load_before": load_before,
            "load_after": load_after, "speed": speed, "stored": stored,
            "revision": revision, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=("sqlite", "postgresql", "both"), default="both")
    parser.add_argument("--sqlite-rows", type=int, default=20_000)
    parser.add_argument("--pg-rows", type=int, default=20_000)
    parser.add_argument("--per-day", type=int, default=200, help="passages a day per bridge")
    parser.add_argument("--templates", type=int, default=500,
                        help="real passages evaluated to synthesise from")
    parser.add_argument("--reps", type=int, default=20)
    parser.add_argument("--ingest-s", type=float, default=10.0)
    parser.add_argument("--workdir", type=Path, default=None,
                        help="where the databases go (default: a new directory under /tmp)")
    parser.add_argument("--pg-load", choices=("copy", "sql"), default="copy",
                        help="PostgreSQL: rows made in Python and COPYed, or made in SQL from "
                        "COPYed templates (see load_postgres)")
    parser.add_argument("--keep", action="store_true", help="keep the databases")
    parser.add_argument("--sqlite-db", type=Path, default=None,
                        help="SQLite file to load into, or to reuse if an earlier run with "
                        "the same sizes loaded it (kept)")
    parser.add_argument("--pg-dir", type=Path, default=None,
                        help="PostgreSQL data directory to load into, or to reuse if an "
                        "earlier run with the same --pg-rows loaded it (kept)")
    parser.add_argument("--write", action="store_true", help="update docs/benchmarks.md")
    args = parser.parse_args()
    if args.workdir is not None:
        Path(args.workdir).mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="bench-store-", dir=args.workdir))
    models, _ = models_source(work)
    command = "`.venv/bin/python benchmarks/bench_store.py " + " ".join(sys.argv[1:]) + "`"
    command = command.strip("`")
    sections = []
    pg: Postgres | None = None
    try:
        t = time.perf_counter()
        sets = real_answers(work, models, args.templates)
        print(f"real answers: {sum(len(s) for s in sets)} in {time.perf_counter() - t:.0f} s",
              flush=True)
        if args.backend in ("sqlite", "both"):
            db = args.sqlite_db or work / "store.db"
            res = run_backend("SQLite", f"sqlite:///{db}", db, sets, args, models, work,
                              args.sqlite_rows,
                              db.with_suffix(".load.json") if args.sqlite_db else None)
            sections.append(("SQLite", report("SQLite", res, command)))
            print(sections[-1][1], flush=True)
            if args.write:
                replace_section(f"{HEADING}: SQLite", sections[-1][1])
            if not args.keep and args.sqlite_db is None:
                db.unlink()
        if args.backend in ("postgresql", "both"):
            pg = Postgres(args.pg_dir or work / "pg")
            name = f"bench_store_{args.pg_rows}"
            sidecar = args.pg_dir / f"{name}.load.json" if args.pg_dir else None
            if sidecar is None or not sidecar.exists():
                pg.create(name)
            res = run_backend("PostgreSQL", pg.url(name), None, sets, args, models, work,
                              args.pg_rows, sidecar)
            sections.append(("PostgreSQL", report("PostgreSQL", res, command)))
            print(sections[-1][1], flush=True)
            if args.write:
                replace_section(f"{HEADING}: PostgreSQL", sections[-1][1])
    finally:
        if pg is not None:
            pg.stop()
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
