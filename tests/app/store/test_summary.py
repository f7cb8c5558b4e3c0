"""GET /v1/bridges/{id}/summary against an independent computation: the bridge's passages
listed through the API, bucketed in Python and reduced with numpy (nearest-rank percentile
ceil(0.95 n)), on both backends; exact equality (the percentile is one of the values)."""

from __future__ import annotations

import math
from collections import defaultdict
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
from fastapi.testclient import TestClient

from tests.app.problems import error_of

START = datetime(2026, 1, 30, 22, 0, tzinfo=UTC)


def _iso(t: datetime) -> str:
    return t.isoformat().replace("+00:00", "Z")


def _seed(client: TestClient) -> list[dict[str, Any]]:
    rng = np.random.default_rng(7)
    passages = []
    for i in range(240):
        when = START + timedelta(minutes=int(rng.integers(0, 60 * 24 * 40)))
        if i == 0:
            when = datetime(2026, 2, 1, tzinfo=UTC)  # on a bucket boundary: in February
        body: dict[str, Any] = {"bridge_id": "paper-23m", "passed_at": _iso(when),
                                "speed_kmh": float(rng.uniform(150, 420))}
        if i % 3 == 0:
            body["measured"] = {"max_deck_acceleration_m_s2": float(rng.uniform(0.2, 2.0))}
        passages.append(body)
    resp = client.post("/v1/passages/batch", json={"passages": passages})
    assert resp.status_code == 201, resp.text
    items, cursor = [], None
    while True:
        params: dict[str, Any] = {"bridge_id": "paper-23m", "limit": 1000}
        if cursor:
            params["cursor"] = cursor
        page = client.get("/v1/passages", params=params).json()
        items += page["items"]
        if not (cursor := page["next_cursor"]):
            return items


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
        for kind, key in (("utilisation", "utilisation"), ("measured", "measured")):
            values: dict[str, list[float]] = defaultdict(list)
            for a in group:
                for r in a["responses"]:
                    if r[key] is not None:
                        values[r["name"]].append(r[key])
            for name, v in values.items():
                s = np.sort(v)
                stats[kind][name] = {"n": len(s), "max": float(s[-1]),
                                     "p95": float(s[math.ceil(0.95 * len(s)) - 1])}
        verdicts = {v: sum(a["verdict"] == v for a in group)
                    for v in ("pass", "warning", "fail", "unknown")}
        out[_iso(start)] = {"passages": len(group), "verdicts": verdicts, **stats}
    return out


def test_summary_buckets_equal_an_independent_reduction(client: TestClient) -> None:
    items = _seed(client)
    assert len(items) == 240
    verdicts = {a["verdict"] for a in items}
    assert len(verdicts) >= 2, f"the speeds give one verdict only: {verdicts}"
    for bucket, since, until in (("month", START - timedelta(days=30), START + timedelta(days=60)),
                                 ("day", START, START + timedelta(days=20)),
                                 ("hour", START + timedelta(days=3), START + timedelta(days=5))):
        resp = client.get("/v1/bridges/paper-23m/summary",
                          params={"bucket": bucket, "since": _iso(since), "until": _iso(until)})
        assert resp.status_code == 200, resp.text
        got = resp.json()
        assert got["since"] == _iso(since) and got["until"] == _iso(until)
        buckets = {b["start"]: {k: b[k] for k in ("passages", "verdicts", "utilisation",
                                                 "measured")} for b in got["buckets"]}
        expected = _expected(items, bucket, since, until)
        assert buckets == expected, bucket
        assert [b["start"] for b in got["buckets"]] == sorted(expected)
        for b in got["buckets"]:
            start = datetime.fromisoformat(b["start"])
            end = datetime.fromisoformat(b["end"])
            assert end > start and _start(end, bucket) == end
    feb = {b["start"]: b for b in client.get(
        "/v1/bridges/paper-23m/summary",
        params={"bucket": "month", "since": "2026-01-01T00:00:00Z",
                "until": "2026-03-01T00:00:00Z"}).json()["buckets"]}
    assert feb["2026-02-01T00:00:00Z"]["end"] == "2026-03-01T00:00:00Z"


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
