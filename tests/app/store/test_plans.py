"""Every listing is served by an index in its order: the query plans of each filter, alone and
with a bridge, both orders, with and without a cursor, have no full scan and no sort. The
summary reads primary-key ranges of the hourly and daily rollups.

SQLite: ``EXPLAIN QUERY PLAN`` of the statement the service runs. PostgreSQL: ``EXPLAIN`` with
sequential scans and sorts priced out, so a plan still showing one has no index to use.
"""

from __future__ import annotations

import itertools
import re
from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
from sqlalchemy import event, text
from sqlalchemy.orm import Session

from app import passage_store as store
from app.db import make_engine

T0 = datetime(2026, 1, 1, tzinfo=UTC)
T1 = datetime(2026, 2, 1, tzinfo=UTC)
#: Each filter alone; the combinations below add a bridge and a time range.
FILTERS: dict[str, dict[str, Any]] = {
    "none": {},
    "since": {"since": T0},
    "until": {"until": T1},
    "range": {"since": T0, "until": T1},
    "verdict": {"verdict": "fail"},
    "governing": {"governing_criterion": "max_wheel_unloading_rate"},
    "verdict+range": {"verdict": "warning", "since": T0, "until": T1},
    "governing+since": {"governing_criterion": "max_deck_acceleration_m_s2", "since": T0},
}
CASES = [(name + ("+bridge" if bridge else ""), {**f, **({"bridge_id": "b"} if bridge else {})})
         for (name, f), bridge in itertools.product(FILTERS.items(), (False, True))]


def _plan(url: str, sql: str) -> list[str]:
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            if engine.dialect.name == "sqlite":
                return [r[-1] for r in conn.execute(text("EXPLAIN QUERY PLAN " + sql))]
            conn.execute(text("SET enable_seqscan = off"))
            conn.execute(text("SET enable_sort = off"))
            return [r[0] for r in conn.execute(text("EXPLAIN " + sql))]
    finally:
        engine.dispose()


@pytest.mark.parametrize("order", ["asc", "desc"])
def test_every_listing_is_an_index_range_in_order(database_url: str, order: str) -> None:
    engine = make_engine(database_url)
    dialect = engine.dialect
    engine.dispose()
    plans = {}
    for (name, filters), with_cursor in itertools.product(CASES, (False, True)):
        args = {"bridge_id": None, "since": None, "until": None, "verdict": None,
                "governing_criterion": None, **filters}
        stmt = store.listing(order=order, **args)
        if with_cursor:
            time_order = store.time_ordered(args["since"], args["until"], args["verdict"],
                                            args["governing_criterion"])
            position = (1_767_225_600_000_000 if time_order else None, 12345)
            stmt = stmt.where(store.after(order, position))
        sql = str(stmt.limit(101).compile(dialect=dialect,
                                          compile_kwargs={"literal_binds": True}))
        plans[(name, with_cursor)] = _plan(database_url, sql)
    # SQLite's table is its primary-key b-tree: "SCAN passages" reads it in seq order, right
    # for the unfiltered listing only
    bad = {k: p for k, p in plans.items()
           if any(("SCAN passages" in s and "INDEX" not in s and k[0] != "none")
                  or "TEMP B-TREE" in s or "Seq Scan" in s or "Sort" in s for s in p)}
    assert not bad, f"listings without an index in {order} order: {bad}"
    uses = " ".join(s for p in plans.values() for s in p)
    for index in ("ix_passages_bridge_seq", "ix_passages_passed", "ix_passages_bridge_passed",
                  "ix_passages_verdict_passed", "ix_passages_bridge_verdict_passed",
                  "ix_passages_governing_passed", "ix_passages_bridge_governing_passed"):
        assert index in uses, f"{index} serves no listing"


@pytest.mark.parametrize("bucket", ["hour", "day", "month"])
def test_the_summary_reads_a_rollup_key_range(database_url: str, bucket: str) -> None:
    """The summary's statements on the rollups (app.passage_store.summary_rows over whole
    hours and days) are each a range of the primary key of the hourly or the daily rollup
    for one bridge: no scan of it, no sort of it. The window starts and ends inside a day,
    so a day or month summary reads whole days from the daily rollup and the hours at either
    end from the hourly one."""
    engine = make_engine(database_url)
    statements: list[tuple[str, Any]] = []

    def grab(conn: Any, cursor: Any, statement: str, parameters: Any, context: Any,
             executemany: bool) -> None:
        statements.append((statement, parameters))

    event.listen(engine, "before_cursor_execute", grab)
    with Session(engine) as session:
        store.summary_rows(session, "b", T0 + timedelta(hours=5), T1 - timedelta(hours=3),
                           bucket)
    event.remove(engine, "before_cursor_execute", grab)
    sqlite = engine.dialect.name == "sqlite"
    plans = []
    with engine.connect() as conn:
        if not sqlite:
            conn.exec_driver_sql("SET enable_seqscan = off")
            conn.exec_driver_sql("SET enable_sort = off")
        for statement, parameters in statements:
            prefix = "EXPLAIN QUERY PLAN " if sqlite else "EXPLAIN "
            plans.append([str(r[-1] if sqlite else r[0])
                          for r in conn.exec_driver_sql(prefix + statement, parameters)])
    engine.dispose()
    tables = ["passage_rollups"] * 2 if bucket == "hour" else [
        "passage_rollups"] * 2 + ["passage_rollups_daily"] * 2 + ["passage_rollups"] * 2
    assert [re.search(r"FROM (passage_rollups\w*)", s)[1] for s, _ in statements] == tables
    for plan, table in zip(plans, tables, strict=True):
        key = "day" if table.endswith("daily") else "hour"
        assert not any(("SCAN" in s and "INDEX" not in s) or "Seq Scan" in s for s in plan), plan
        if sqlite:
            assert (f"SEARCH {table} USING PRIMARY KEY (bridge_id=? AND {key}>? AND "
                    f"{key}<?)") in plan, plan
        else:
            assert f"Index Scan using {table}_pkey" in "\n".join(plan), plan
            cond = next(s for s in plan if "Index Cond" in s)
            assert "bridge_id" in cond and f"{key} >=" in cond and f"{key} <" in cond, plan
    # the histograms unsorted (any order merges alike); the aggregate sorts its buckets only
    # (GROUP BY a bucket start: a temporary b-tree of the window's rollup rows on SQLite, a
    # sort of the hashed buckets on PostgreSQL)
    for histograms in plans[1::2]:
        assert not any("TEMP B-TREE" in s or "Sort" in s for s in histograms), histograms
