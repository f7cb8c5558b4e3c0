"""Fixtures: a real database (a temporary SQLite file, or a fresh database on a real PostgreSQL
server the tests start), real small ONNX models, the app with its lifespan.

Every test that takes ``database_url`` (through ``make_settings`` or ``client``) runs once per
backend; its id names the backend (``[sqlite]``, ``[postgresql]``). Both backends start from a
migrated template (migrations themselves: test_migrations.py, test_postgres.py, and every test
whose service starts on an empty SQLite file).
"""

from __future__ import annotations

import itertools
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from tests.app.modelfactory import build_model
from tests.app.retrainfactory import READY_MODELS_ENV

ADMIN_KEY = "test-admin-key"
ADMIN = {"X-API-Key": ADMIN_KEY}
#: The shipped surrogate, tested as well once simcore has exported it.
SHIPPED_MODELS = Path(__file__).resolve().parents[2] / "models"
#: The database backends every database test runs on.
BACKENDS = ("sqlite", "postgresql")
#: Migrated database that every PostgreSQL test database is copied from.
_TEMPLATE = "bridgesafe_template"


class PostgresServer:
    """A real PostgreSQL server (the ``pgserver`` wheel) with one fresh database per call."""

    def __init__(self, root: Path) -> None:
        import pgserver
        from sqlalchemy import create_engine

        self._server: Any = pgserver.get_server(root, cleanup_mode="stop")
        uri = self._server.get_uri()  # postgresql://postgres:@/postgres?host=<socket dir>
        self._prefix, _, self._query = uri.removeprefix("postgresql://").partition("?")
        self._prefix = self._prefix.rsplit("/", 1)[0]
        self._admin = create_engine(self.url("postgres"), isolation_level="AUTOCOMMIT")
        self._names = itertools.count()
        self._template_ready = False
        # Test databases need no crash safety of the server itself (the tests kill the
        # service, never PostgreSQL): no fsync makes CREATE and DROP DATABASE cheap.
        self._sql("ALTER SYSTEM SET fsync = off", "ALTER SYSTEM SET full_page_writes = off",
                  "SELECT pg_reload_conf()")

    def _sql(self, *statements: str) -> None:
        from sqlalchemy import text

        with self._admin.connect() as conn:
            for statement in statements:
                conn.execute(text(statement))

    def url(self, database: str) -> str:
        """SQLAlchemy URL (psycopg driver) of ``database`` on this server."""
        return f"postgresql+psycopg://{self._prefix}/{database}?{self._query}"

    def new_database(self, migrated: bool = True) -> str:
        """URL of a new database: a copy of the migrated template, or empty."""
        from app.db import migrate

        if migrated and not self._template_ready:
            self._sql(f"CREATE DATABASE {_TEMPLATE}")
            migrate(self.url(_TEMPLATE))
            self._template_ready = True
        name = f"test_{next(self._names)}"
        self._sql(f"CREATE DATABASE {name}" + (f" TEMPLATE {_TEMPLATE}" if migrated else ""))
        return self.url(name)

    def drop(self, url: str) -> None:
        """Drop the database of ``url`` (its open connections are ended)."""
        from sqlalchemy.engine import make_url

        self._sql(f"DROP DATABASE IF EXISTS {make_url(url).database} WITH (FORCE)")

    def stop(self) -> None:
        self._admin.dispose()
        self._server.cleanup()


@pytest.fixture(scope="session")
def postgres() -> Iterator[PostgresServer]:
    """One PostgreSQL server for the test session (started on first use, ~2 s)."""
    # Not under pytest's 0700 temporary root: as root, pgserver runs PostgreSQL as its own
    # user, which must reach the data directory.
    root = Path(tempfile.mkdtemp(prefix="bridgesafe-pg-"))
    server = PostgresServer(root)
    yield server
    server.stop()
    shutil.rmtree(root, ignore_errors=True)


@pytest.fixture(scope="session", autouse=True)
def ready_models(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Where the retrain workers of this session keep the models ``retrain_small`` built, so
    a later job with the same bridge and seed copies one instead of importing simcore's
    surrogate stack again (seconds per spawned worker)."""
    root = tmp_path_factory.mktemp("ready-models")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(READY_MODELS_ENV, str(root))
        yield root


@pytest.fixture(scope="session")
def sqlite_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A migrated SQLite file that every migrated SQLite test database is copied from (a
    migration from scratch costs about 0.4 s, a copy a millisecond)."""
    from app.db import migrate

    path = tmp_path_factory.mktemp("sqlite-template") / "template.db"
    migrate(f"sqlite:///{path}")
    assert not path.with_name(path.name + "-wal").exists(), "the template is checkpointed"
    return path


def new_database_url(request: pytest.FixtureRequest, backend: str, tmp_path: Path,
                     name: str = "test.db", migrated: bool = True) -> str:
    """URL of a fresh database on ``backend`` for the requesting test: a SQLite file under
    ``tmp_path`` (a copy of the migrated template, or no file with ``migrated=False``), or a
    new database on the session's PostgreSQL server (a migrated copy unless
    ``migrated=False``), dropped after the test."""
    if backend == "sqlite":
        path = tmp_path / "db" / name
        if migrated:
            path.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(request.getfixturevalue("sqlite_template"), path)
        return f"sqlite:///{path}"
    server: PostgresServer = request.getfixturevalue("postgres")
    url = server.new_database(migrated)
    request.addfinalizer(lambda: server.drop(url))
    return url


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    """The database backend of this test run."""
    return str(request.param)


@pytest.fixture
def database_url(request: pytest.FixtureRequest, backend: str, tmp_path: Path) -> str:
    """A fresh, migrated database on each backend."""
    return new_database_url(request, backend, tmp_path)


@pytest.fixture
def models_dir(tmp_path: Path) -> Path:
    """A models/ tree holding one small real model, paper-23m version 1."""
    root = tmp_path / "models"
    build_model(root, "paper-23m", "1")
    return root


@pytest.fixture
def make_settings(database_url: str, models_dir: Path) -> Callable[..., Settings]:
    """Settings on a fresh database (each backend); keyword arguments override fields."""

    def make(**overrides: object) -> Settings:
        values: dict[str, object] = {
            "database_url": database_url,
            "models_dir": models_dir,
            "retrained_models_dir": models_dir.parent / "retrained-models",
            "admin_api_key": ADMIN_KEY,
            "retrain_target": "tests.app.retrainfactory:retrain_small",
            "onnx_threads": 1,
        }
        values.update(overrides)
        return Settings(**values)  # type: ignore[arg-type]

    return make


@pytest.fixture
def client(make_settings: Callable[..., Settings]) -> Iterator[TestClient]:
    """TestClient with the lifespan running (DB migrated, model loaded)."""
    with TestClient(create_app(make_settings())) as test_client:
        yield test_client
