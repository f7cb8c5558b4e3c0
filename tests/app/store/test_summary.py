"""GET /v1/bridges/{id}/summary against an independent computation: the bridge's passages
listed through the API, bucketed in Python and reduced with numpy (nearest-rank percentile
ceil(0.95 n)), on both backends. Counts, verdict counts, n and max are exact; the reported
p95 comes from the hourly rollup's histograms (app.passage_rollup) and lies in
[exact, exact * 1.01] (float slack 1e-12) and at most the maximum. The rollup the writer
maintains equals one rebuilt from the stored passages byte for byte, also with two writers
committing into the same hour at once; archived passages keep their whole hours."""

from __future__ import annotations

import math
import threading
import uuid
from collections import defaultdict
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
from fastapi.testclient import TestClient
from sqlalchemy import insert, select

from app import passage_rollup
from app.archive import Archive
from app.db import make_engine
from app.main import create_app
from app.orm import passages_table
from app.schemas.summary import BridgeSummary
from app.settings import Settings
from tests.app.problems import error_of

START = datetime(2026, 1, 30, 22, 0, tzinfo=UTC)
#: Start of the hours where many passages come one commit after another.
DENSE = START + timedelta(days=3)
#: p95 may exceed the exact value by the bin ratio 1.01 (and float rounding of the edges).
P95_RATIO = 1.01 * (1 + 1e-12)


def _rollups(conn: Any) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The hourly and the daily rollup rows."""
    return (passage_rollup.stored(conn, level=passage_rollup.HOURLY),
            passage_rollup.stored(conn, level=passage_rollup.DAILY))


def _iso(t: datetime) -> str:
    return t.isoformat().replace("+00:00", "Z")


def _body(rng: np.random.Generator, when: datetime, measured: bool) -> dict[str, Any]:
    body: dict[str, Any] = {"bridge_id": "paper-23m", "passed_at": _iso(when),
                            "speed_kmh": float(rng.uniform(150, 420))}
    if measured:
        body["measured"] = {"max_deck_acceleration_m_s2": float(rng.uniform(0.2, 2.0))}
    return body


def _listed(client: TestClient) -> list[dict[str, Any]]:
    items, cursor = [], None
    while True:
        params: dict[str, Any] = {"bridge_id": "paper-23m", "limit": 1000}
        if cursor:
            params["cursor"] = cursor
        page = client.get("/v1/passages", params=params).json()
        items += page["items"]
        if not (cursor := page["next_cursor"]):
            return items


def _seed(client: TestClient) -> list[dict[str, Any]]:
    """240 passages over 40 days in one batch, then 60 in three hours from DENSE in
    commits of 1 to 10 (merged into the rollup rows the batch made)."""
    rng = np.random.default_rng(7)
    passages = []
    for i in range(240):
        when = START + timedelta(minutes=int(rng.integers(0, 60 * 24 * 40)))
        if i == 0:
            when = datetime(2026, 2, 1, tzinfo=UTC)  # on a bucket boundary: in February
        passages.append(_body(rng, when, i % 3 == 0))
    resp = client.post("/v1/passages/batch", json={"passages": passages})
    assert resp.status_code == 201, resp.text
    dense = [_body(rng, DENSE + timedelta(seconds=int(rng.integers(0, 3 * 3600))), i % 2 == 0)
             for i in range(60)]
    for size in (1, 1, 2, 3, 4, 5, 10, 10, 10, 10, 4):
        batch, dense = dense[:size], dense[size:]
        resp = client.post("/v1/passages/batch", json={"passages": batch})
        assert resp.status_code == 201, resp.text
    assert not dense
    return _listed(client)


def _start(t: datetime, bucket: str) -> datetime:
    if bucket == "month":
        return t.replace(day=1, hour=0, minute=0, second=0, microsecond=0)
    if bucket == "day":
        return t.replace(hour=0, minute=0, second=0, microsecond=0)
    return t.replace(minute=0, second=0, microsecond=0)


def _expected(items: list[dict[str, Any]], bucket: str, since: datetime, until: datetime
              ) -> dict[str, dict[str, Any]]:
    groups: dict[datetime, list[dict[str, Any]]] = defaultdict(list)
    for a in items:
        t = datetime.fromisoformat(a["passed_at"])
        if since <= t < until:
            groups[_start(t, bucket)].append(a)
    out = {}
    for start, group in groups.items():
        stats: dict[str, dict[str, Any]] = {"utilisation": {}, "measured": {}}
        for kind in stats:
            values: dict[str, list[float]] = defaultdict(list)
            for a in group:
                for r in a["responses"]:
                    if r[kind] is not None:
                        values[r["name"]].append(r[kind])
            for name, v in values.items():
                s = np.sort(v)
                stats[kind][name] = {"n": len(s), "max": float(s[-1]),
                                     "p95": float(s[math.ceil(0.95 * len(s)) - 1])}
        verdicts = {v: sum(a["verdict"] == v for a in group)
                    for v in ("pass", "warning", "fail", "unknown")}
        out[_iso(start)] = {"passages": len(group), "verdicts": verdicts, **stats}
    return out


def _check(client: TestClient, items: list[dict[str, Any]], bucket: str, since: datetime,
           until: datetime) -> dict[str, Any]:
    """The summary of the window against :func:`_expected` of ``items``; returns it."""
    resp = client.get("/v1/bridges/paper-23m/summary",
                      params={"bucket": bucket, "since": _iso(since), "until": _iso(until)})
    assert resp.status_code == 200, resp.text
    got = resp.json()
    # the answer is built without pydantic: it must be what the documented model gives
    assert BridgeSummary.model_validate(got).model_dump(mode="json") == got
    assert got["since"] == _iso(since) and got["until"] == _iso(until)
    expected = _expected(items, bucket, since, until)
    assert [b["start"] for b in got["buckets"]] == sorted(expected), (bucket, since)
    for b in got["buckets"]:
        want = expected[b["start"]]
        where = (bucket, since, b["start"])
        assert (b["passages"], b["verdicts"]) == (want["passages"], want["verdicts"]), where
        for kind in ("utilisation", "measured"):
            assert b[kind].keys() == want[kind].keys(), where
            for name, stat in b[kind].items():
                exact = want[kind][name]
                assert (stat["n"], stat["max"]) == (exact["n"], exact["max"]), (where, name)
                assert exact["p95"] <= stat["p95"] <= min(exact["p95"] * P95_RATIO,
                                                          stat["max"]), (where, name)
        start, end = datetime.fromisoformat(b["start"]), datetime.fromisoformat(b["end"])
        assert end > start and _start(end, bucket) == end
    return dict(got)


#: (bucket, since, until): whole hours, partial hours at either end, one partial hour, and a
#: month boundary with a partial hour after it.
WINDOWS = [
    ("month", START - timedelta(days=30), START + timedelta(days=60)),
    ("day", START, START + timedelta(days=20)),
    ("hour", START + timedelta(days=3), START + timedelta(days=5)),
    ("day", DENSE + timedelta(minutes=17, seconds=23.5), START + timedelta(days=19, hours=7,
                                                                            minutes=41)),
    ("hour", DENSE + timedelta(minutes=10), DENSE + timedelta(minutes=50)),
    ("hour", DENSE + timedelta(hours=1), DENSE + timedelta(hours=2, minutes=30)),
    ("month", datetime(2026, 1, 31, 7, 30, tzinfo=UTC), datetime(2026, 2, 1, 0, 30, tzinfo=UTC)),
]


def test_summary_buckets_equal_an_independent_reduction(client: TestClient) -> None:
    items = _seed(client)
    assert len(items) == 300
    verdicts = {a["verdict"] for a in items}
    assert len(verdicts) >= 2, f"the speeds give one verdict only: {verdicts}"
    for bucket, since, until in WINDOWS:
        got = _check(client, items, bucket, since, until)
        assert got["buckets"], (bucket, since)
    dense = _check(client, items, "hour", DENSE, DENSE + timedelta(hours=3))["buckets"]
    assert sum(b["passages"] for b in dense) == 60
    feb = {b["start"]: b for b in client.get(
        "/v1/bridges/paper-23m/summary",
        params={"bucket": "month", "since": "2026-01-01T00:00:00Z",
                "until": "2026-03-01T00:00:00Z"}).json()["buckets"]}
    assert feb["2026-02-01T00:00:00Z"]["end"] == "2026-03-01T00:00:00Z"


def test_writer_rollup_equals_rebuild_and_survives_the_archive(
        client: TestClient, database_url: str, tmp_path: Path) -> None:
    items = _seed(client)
    engine = make_engine(database_url)
    try:
        with engine.begin() as conn:
            written = _rollups(conn)
            assert passage_rollup.rebuild(conn) == sum(map(len, written))
            assert _rollups(conn) == written
        for level in written:
            assert sum(r["passages"] for r in level) == len(items)
        before = {w: client.get("/v1/bridges/paper-23m/summary", params={
            "bucket": w[0], "since": _iso(w[1]), "until": _iso(w[2])}).json()
            for w in WINDOWS[:3]}
        cutoff = START + timedelta(days=10)
        result = Archive(engine, tmp_path / "archive", cutoff).run()
        assert result.passages > 0
    finally:
        engine.dispose()
    stored = _listed(client)
    assert len(stored) < len(items)
    for w, summary in before.items():  # whole hours only: unchanged
        resp = client.get("/v1/bridges/paper-23m/summary", params={
            "bucket": w[0], "since": _iso(w[1]), "until": _iso(w[2])})
        assert resp.json() == summary, w
    # a partial hour counts the stored passages only, the whole hours after it all of them
    since, until = DENSE + timedelta(minutes=17), DENSE + timedelta(hours=3)
    first_hour = DENSE + timedelta(hours=1)
    counted = [a for a in stored if datetime.fromisoformat(a["passed_at"]) < first_hour] + [
        a for a in items if datetime.fromisoformat(a["passed_at"]) >= first_hour]
    def within(group: list[dict[str, Any]]) -> int:
        return sum(since <= datetime.fromisoformat(a["passed_at"]) < until for a in group)

    assert within(counted) < within(items), "passages of the partial hour were archived"
    _check(client, counted, "day", since, until)


def test_concurrent_writers_into_one_hour(make_settings: Callable[..., Settings]) -> None:
    """Two engines in two threads commit passages (the writer's insert and rollup merge)
    into the same two hours at once: no unique violation, and the rollup equals a rebuild."""
    settings = make_settings()
    with TestClient(create_app(settings)) as client:
        resp = client.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300.0,
                                                 "passed_at": _iso(DENSE)})
        assert resp.status_code == 201, resp.text
    engines = [make_engine(settings.database_url) for _ in range(2)]
    with engines[0].connect() as conn:
        template = dict(conn.execute(select(passages_table)).one()._mapping)
    del template["seq"]
    column = "max_deck_acceleration_m_s2_utilisation"
    barrier = threading.Barrier(2)
    errors: list[BaseException] = []

    def write(k: int) -> None:
        rng = np.random.default_rng(k)
        try:
            barrier.wait()
            for i in range(40):
                rows = [{**template, "id": uuid.uuid4().hex, "client_passage_id": None,
                         "verdict": ("pass", "warning", "fail")[(i + j) % 3],
                         "passed_at": DENSE + timedelta(minutes=int(rng.integers(0, 120))),
                         column: float(rng.uniform(0.1, 1.5))}
                        for j in range(1 + i % 3)]
                with engines[k].begin() as conn:
                    conn.execute(insert(passages_table), rows)
                    passage_rollup.add(conn, rows)
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    try:
        assert not errors, errors
        with engines[0].begin() as conn:
            written = _rollups(conn)
            passage_rollup.rebuild(conn)
            assert _rollups(conn) == written
        for level in written:
            assert sum(r["passages"] for r in level) == 1 + 2 * sum(1 + i % 3 for i in range(40))
        assert len(written[0]) == 2 and len(written[1]) == 1
    finally:
        for e in engines:
            e.dispose()


def test_summary_refuses_bad_windows_and_unknown_bridges(client: TestClient) -> None:
    url = "/v1/bridges/paper-23m/summary"
    resp = client.get(url, params={"since": "2026-02-01T00:00:00Z",
                                   "until": "2026-01-01T00:00:00Z"})
    assert resp.status_code == 422 and error_of(resp)[0] == "validation_error"
    assert "query.since" in [f["field"] for f in resp.json()["fields"]]
    resp = client.get(url, params={"bucket": "hour", "since": "2020-01-01T00:00:00Z",
                                   "until": "2026-01-01T00:00:00Z"})
    assert resp.status_code == 422 and "10000" in error_of(resp)[1]
    resp = client.get(url, params={"bucket": "week"})
    assert resp.status_code == 422 and "query.bucket" in [f["field"] for f in resp.json()["fields"]]
    assert client.get("/v1/bridges/nowhere/summary").status_code == 404
    empty = client.get(url).json()
    assert empty["bucket"] == "day" and empty["buckets"] == []
    until = datetime.fromisoformat(empty["until"])
    assert until - datetime.fromisoformat(empty["since"]) == timedelta(days=365)


def test_the_last_representable_month_and_day(client: TestClient) -> None:
    """A passage late in December 9999 (passage times go up to 9999-12-30T23:59:59Z): its
    month ends past what a datetime holds, so the bucket ends at the largest datetime; the
    day and hour buckets and the whole-day/whole-hour split work up to the edge (these were
    a 500)."""
    last = "9999-12-30T23:59:59Z"
    for passed_at in ("9999-12-15T12:00:00Z", "9999-12-30T23:30:00Z"):
        resp = client.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 280.0,
                                                 "passed_at": passed_at})
        assert resp.status_code == 201, resp.text
    url = "/v1/bridges/paper-23m/summary"
    for bucket, starts, end in (
            ("month", ["9999-12-01T00:00:00Z"], "9999-12-31T23:59:59.999999Z"),
            ("day", ["9999-12-15T00:00:00Z", "9999-12-30T00:00:00Z"], "9999-12-31T00:00:00Z"),
            ("hour", ["9999-12-30T23:00:00Z"], "9999-12-31T00:00:00Z")):
        since = "9999-12-30T20:00:00Z" if bucket == "hour" else "9999-11-01T00:00:00Z"
        resp = client.get(url, params={"bucket": bucket, "since": since, "until": last})
        assert resp.status_code == 200, (bucket, resp.text)
        got = resp.json()
        assert BridgeSummary.model_validate(got).model_dump(mode="json") == got
        assert [b["start"] for b in got["buckets"]] == starts, bucket
        assert got["buckets"][-1]["end"] == end, bucket
        assert sum(b["passages"] for b in got["buckets"]) == (1 if bucket == "hour" else 2)
