"""PostgreSQL specifics: every migration upgrades and downgrades on a real server, and the
start-up lock lets processes started together take turns."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
from alembic import command
from sqlalchemy import create_engine, inspect

from app.db import startup_lock
from tests.app.conftest import new_database_url
from tests.app.test_migrations import _alembic

TABLES = {"bridges", "models", "passages", "jobs", "drift_tests", "alerts", "state_posteriors",
          "state_adoptions", "api_keys", "service_revision"}


def _tables(url: str) -> set[str]:
    engine = create_engine(url)
    try:
        return set(inspect(engine).get_table_names())
    finally:
        engine.dispose()


def test_every_migration_upgrades_and_downgrades(request: pytest.FixtureRequest,
                                                 tmp_path: Path) -> None:
    url = new_database_url(request, "postgresql", tmp_path, migrated=False)
    cfg = _alembic(url)
    command.upgrade(cfg, "head")
    assert TABLES <= _tables(url)
    command.downgrade(cfg, "base")
    assert not TABLES & _tables(url)
    command.upgrade(cfg, "head")
    assert TABLES <= _tables(url)


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_startup_lock_is_held_by_one_process_at_a_time(
    request: pytest.FixtureRequest, tmp_path: Path, backend: str
) -> None:
    url = new_database_url(request, backend, tmp_path)
    inside: list[int] = []
    overlaps: list[int] = []

    def start(i: int) -> None:
        with startup_lock(url):
            if inside:
                overlaps.append(i)
            inside.append(i)
            time.sleep(0.2)
            inside.remove(i)

    threads = [threading.Thread(target=start, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not overlaps
