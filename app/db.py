"""Engine creation (durable SQLite pragmas), sessions and Alembic migration."""

from __future__ import annotations

import fcntl
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sqlalchemy import Connection, Engine, create_engine, event, text
from sqlalchemy.engine import make_url
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session, sessionmaker

#: SQLite busy timeout, ms: the retrain worker process writes job progress concurrently.
SQLITE_BUSY_TIMEOUT_MS = 10_000
#: PostgreSQL advisory lock key held while a process migrates and registers (start-up).
STARTUP_LOCK_KEY = 0x6272_6964_6765  # "bridge"


def _sqlite_pragmas(dbapi_conn: Any, _record: Any) -> None:
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA synchronous=FULL")
    cur.execute("PRAGMA foreign_keys=ON")
    cur.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
    cur.close()


def make_engine(url: str) -> Engine:
    """Create an engine; SQLite files get WAL + synchronous=FULL and their directory.

    Parameters
    ----------
    url
        Any SQLAlchemy URL, e.g. ``sqlite:///data/bridgesafe.db`` or ``postgresql+psycopg://...``.
    """
    parsed = make_url(url)
    kwargs: dict[str, Any] = {"pool_pre_ping": True}
    if parsed.get_backend_name() == "sqlite":
        if parsed.database and parsed.database != ":memory:":
            Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
        kwargs["connect_args"] = {"check_same_thread": False}
        engine = create_engine(url, **kwargs)
        event.listen(engine, "connect", _sqlite_pragmas)
        return engine
    return create_engine(url, **kwargs)


@contextmanager
def driver_connection(conn: Connection, statement: str | None = None) -> Iterator[Any]:
    """The DBAPI connection under ``conn`` (``sqlite3`` or ``psycopg``), for statements sent
    to the driver in ``conn``'s transaction; the driver's errors are raised as SQLAlchemy
    raises them from its own execution (``IntegrityError``, ``OperationalError``, ... with
    the driver's exception as ``orig``). A broken connection is found by the pool's pre-ping
    at the next checkout."""
    dbapi = conn.dialect.loaded_dbapi
    try:
        yield conn.connection.driver_connection
    except dbapi.Error as exc:
        raise DBAPIError.instance(statement, None, exc, dbapi.Error,
                                  dialect=conn.dialect) from exc


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    """Session factory bound to ``engine`` (objects stay usable after commit)."""
    return sessionmaker(engine, expire_on_commit=False)


def answers(engine: Engine) -> bool:
    """Whether the database answers a ``SELECT 1`` (readiness probe)."""
    try:
        with engine.connect() as conn:
            conn.execute(text("SELECT 1"))
    except Exception:
        return False
    return True


def migrate(url: str) -> None:
    """Upgrade the database at ``url`` to the newest Alembic revision."""
    from alembic import command
    from alembic.config import Config

    here = Path(__file__).resolve().parent
    cfg = Config(str(here / "alembic.ini"))
    cfg.set_main_option("script_location", str(here / "migrations"))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    command.upgrade(cfg, "head")


@contextmanager
def startup_lock(url: str) -> Iterator[None]:
    """Hold a lock across processes sharing the database at ``url`` while one starts up
    (migration, default bridge, model registration), so workers started together take turns.

    PostgreSQL: a session advisory lock; SQLite: ``flock`` on ``<database>.startup.lock``
    (in-memory databases need none).
    """
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        if not parsed.database or parsed.database == ":memory:":
            yield
            return
        path = Path(parsed.database + ".startup.lock")
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("a") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)
        return
    engine = create_engine(url)
    try:
        with engine.connect() as conn:
            conn.execute(text("SELECT pg_advisory_lock(:key)"), {"key": STARTUP_LOCK_KEY})
            conn.commit()
            try:
                yield
            finally:
                conn.execute(text("SELECT pg_advisory_unlock(:key)"), {"key": STARTUP_LOCK_KEY})
                conn.commit()
    finally:
        engine.dispose()
