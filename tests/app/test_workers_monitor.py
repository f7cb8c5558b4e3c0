"""Drift tests with several processes: two monitors and passage writers (as two worker
processes have) on one database step one CUSUM per output in commit order and keep one open
alert per output and direction."""

from __future__ import annotations

import asyncio
from typing import Any

from sqlalchemy import select

from app.db import make_engine, make_sessionmaker, migrate
from app.monitoring.cusum import CusumParams, CusumState, step
from app.monitoring.monitor import Batch, Monitor, Residuals
from app.orm import AlertRow, passages_table
from app.services.bridges import ensure_default
from app.writer import PassageWriter
from tests.app.passagefactory import stored

PARAMS = CusumParams(reference=0.5, threshold=4.0, clip=4.0)
OUTPUT = "max_deck_acceleration_m_s2"


def _passage(z: float, i: int) -> tuple[list[dict[str, Any]], Batch, dict[int, Any]]:
    row, contexts = stored(i)
    row["bridge_id"] = "paper-23m"
    residuals = Residuals("paper-23m", row["id"], row["passed_at"], {OUTPUT: z})
    return [row], Batch(residuals=[residuals]), contexts


def test_two_writers_step_one_drift_test(database_url: str) -> None:
    migrate(database_url)
    engines = [make_engine(database_url) for _ in range(2)]
    with make_sessionmaker(engines[0])() as session:
        ensure_default(session)
    monitors = [Monitor(engine, PARAMS) for engine in engines]
    writers = [PassageWriter(e, 100, m) for e, m in zip(engines, monitors, strict=True)]
    for writer in writers:
        writer.start()
    zs = [1.5] * 12 + [-0.2] * 4 + [1.5] * 12

    async def feed() -> None:  # alternately through the two "processes", each awaited
        for i, z in enumerate(zs):
            await writers[i % 2].write(*_passage(z, i))

    asyncio.run(feed())
    for writer in writers:
        writer.stop()
    expected, crossings = CusumState(), 0
    for z in zs:
        expected, crossed = step(expected, z, PARAMS)
        crossings += len(crossed)
    assert crossings >= 2, "the stream crosses the threshold more than once"
    for monitor in monitors:
        ((output, state, last_z),) = monitor.drift("paper-23m")
        assert (output, state, last_z) == (OUTPUT, expected, zs[-1])
    with engines[0].connect() as conn:
        alerts = list(conn.execute(select(AlertRow)))
        assert len(conn.execute(select(passages_table.c.id)).all()) == len(zs)
    assert len(alerts) == 1, "one open alert per output and direction"
    assert alerts[0].n_crossings == crossings
    for engine in engines:
        engine.dispose()
