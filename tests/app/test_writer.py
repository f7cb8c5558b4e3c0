"""Group-commit writer: rows committed together, conflicts isolated per request."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from sqlalchemy import func, select

from app.db import make_engine, migrate
from app.monitoring.cusum import CusumParams
from app.monitoring.monitor import Monitor
from app.orm import passages_table
from app.writer import DuplicatePassage, PassageWriter
from tests.app.passagefactory import stored


async def write(writer: PassageWriter, i: int, key: str | None = None) -> None:
    row, contexts = stored(i, key)
    await writer.write([row], None, contexts)


def test_concurrent_writes_share_commits_and_conflicts_stay_local(database_url: str) -> None:
    url = database_url
    migrate(url)
    engine = make_engine(url)
    writer = PassageWriter(engine, max_rows=500, monitor=Monitor(engine, CusumParams()))
    writer.start()

    async def grouped() -> None:
        await asyncio.gather(*(write(writer, i) for i in range(200)))

    asyncio.run(grouped())
    assert writer.commits < 50, f"{writer.commits} commits for 200 rows: no grouping"

    async def conflicting() -> list[object]:
        jobs = [write(writer, i) for i in range(200, 300)]
        jobs += [write(writer, 1000, "k"), write(writer, 1001, "k")]
        return await asyncio.gather(*jobs, return_exceptions=True)

    results = asyncio.run(conflicting())
    writer.stop()
    errors = [r for r in results if isinstance(r, BaseException)]
    assert len(errors) == 1 and isinstance(errors[0], DuplicatePassage), errors
    with engine.connect() as conn:
        assert conn.scalar(select(func.count()).select_from(passages_table)) == 301


def test_sqlite_is_wal_and_synchronous_full(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'sub' / 'p.db'}")
    with engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == 2, "2 = FULL"


@pytest.mark.parametrize("n", [1, 3])
def test_stop_drains_the_queue(database_url: str, n: int) -> None:
    url = database_url
    migrate(url)
    engine = make_engine(url)
    writer = PassageWriter(engine, max_rows=10, monitor=Monitor(engine, CusumParams()))
    writer.start()

    async def scenario() -> None:
        await asyncio.gather(*(write(writer, i) for i in range(n)))

    asyncio.run(scenario())
    writer.stop()
    assert writer.commits >= 1, "queued rows committed before the thread stopped"


def test_a_context_is_inserted_once_per_writer_and_a_failed_commit_forgets_it(
        database_url: str) -> None:
    """The writer skips contexts it committed itself (a context is never deleted); those of a
    rolled-back commit are inserted again by the next one."""
    from sqlalchemy import event

    from app.orm import passage_contexts_table

    migrate(database_url)
    engine = make_engine(database_url)
    first = PassageWriter(engine, max_rows=500, monitor=Monitor(engine, CusumParams()))
    first.start()
    asyncio.run(write(first, 0, "a"))
    first.stop()
    inserts: list[str] = []

    @event.listens_for(engine, "before_cursor_execute")
    def seen(_conn: object, _cursor: object, statement: str, *_: object) -> None:
        if statement.lstrip().upper().startswith("INSERT INTO PASSAGE_CONTEXTS"):
            inserts.append(statement)

    writer = PassageWriter(engine, max_rows=500, monitor=Monitor(engine, CusumParams()))
    writer.start()
    with pytest.raises(DuplicatePassage):  # key "a" is stored: rolled back
        asyncio.run(write(writer, 1, "a"))
    for i in (2, 3, 4):
        asyncio.run(write(writer, i))
    writer.stop()
    assert len(inserts) == 2, inserts  # the rolled-back commit's and the next one's only
    with engine.connect() as conn:
        assert conn.scalar(select(func.count()).select_from(passage_contexts_table)) == 1
        assert conn.scalar(select(func.count()).select_from(passages_table)) == 4


def test_insert_passages_binds_times_and_conflicts_as_sqlalchemy_does(database_url: str) -> None:
    # PostgreSQL takes the driver's path (app.passage_store.insert_passages): a naive time is
    # UTC whatever the session's time zone, and a taken id raises SQLAlchemy's IntegrityError
    from datetime import UTC, datetime

    from sqlalchemy import text
    from sqlalchemy.exc import IntegrityError

    from app.passage_store import insert_contexts, insert_passages

    migrate(database_url)
    engine = make_engine(database_url)
    row, contexts = stored(7)
    when = datetime(2026, 3, 29, 1, 30, tzinfo=UTC)  # the hour Europe's clocks skip
    with engine.begin() as conn:
        if conn.dialect.name == "postgresql":
            conn.execute(text("SET TIME ZONE 'Europe/Berlin'"))
        insert_contexts(conn, contexts)
        insert_passages(conn, [{**row, "passed_at": when.replace(tzinfo=None)}])
    with engine.connect() as conn:
        stored_at = conn.execute(select(passages_table.c.passed_at)).scalar_one()
    assert stored_at == when, f"{stored_at} stored for {when}"
    with pytest.raises(IntegrityError), engine.begin() as conn:
        insert_passages(conn, [row])
    engine.dispose()
