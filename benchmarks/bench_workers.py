"""Several workers (issue 11): POST /v1/passages throughput with 1 and 2 uvicorn workers on one
PostgreSQL database.

Starts a real PostgreSQL server (the ``pgserver`` wheel) in a temporary directory and, per
worker count, a fresh database and ``python -m app.cli serve --workers n`` on a free loopback
port; then 32 keep-alive clients post passages back to back (bench_service's load generator)
and every acknowledged id is looked up in the database. Prints a markdown section; ``--write``
replaces the "## Several workers on PostgreSQL (issue 11)" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
from bench_service import REPO, burst, free_port, models_source
from report import replace_section

HEADING = "## Several workers on PostgreSQL (issue 11)"


class Postgres:
    """A throw-away PostgreSQL server with one new database per call of :meth:`database`."""

    def __init__(self, root: Path) -> None:
        import pgserver
        from sqlalchemy import create_engine

        self.server: Any = pgserver.get_server(root, cleanup_mode="stop")
        prefix, _, self.query = self.server.get_uri().removeprefix("postgresql://").partition("?")
        self.prefix = prefix.rsplit("/", 1)[0]
        self.admin = create_engine(self.url("postgres"), isolation_level="AUTOCOMMIT")
        self.count = 0

    def url(self, name: str) -> str:
        return f"postgresql+psycopg://{self.prefix}/{name}?{self.query}"

    def create(self, name: str) -> None:
        """(Re)create the empty database ``name``."""
        from sqlalchemy import text

        with self.admin.connect() as conn:
            conn.execute(text(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)"))
            conn.execute(text(f"CREATE DATABASE {name}"))

    def database(self) -> str:
        from sqlalchemy import text

        self.count += 1
        with self.admin.connect() as conn:
            conn.execute(text(f"CREATE DATABASE bench_{self.count}"))
        return self.url(f"bench_{self.count}")

    def stop(self) -> None:
        self.admin.dispose()
        self.server.cleanup()


def serve(url: str, models: Path, port: int, workers: int) -> subprocess.Popen[bytes]:
    env = {**os.environ, "DATABASE_URL": url, "MODELS_DIR": str(models)}
    env.pop("ADMIN_API_KEY", None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(port),
         "--workers", str(workers)],
        cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    ready = 0
    while ready < 4 * workers:  # several answers in a row: every worker has started
        try:
            ok = httpx.get(f"http://127.0.0.1:{port}/health/ready", timeout=2).status_code == 200
            ready = ready + 1 if ok else 0
        except httpx.TransportError:
            ready = 0
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError("server did not start")
        time.sleep(0.2)
    return proc


def stored(url: str, ids: list[str]) -> int:
    from sqlalchemy import create_engine, text

    engine = create_engine(url)
    with engine.connect() as conn:
        found = {r[0] for r in conn.execute(text("SELECT id FROM passages"))}
    engine.dispose()
    return len(set(ids) & found)


def run(workers: int, pg: Postgres, models: Path, requests: int) -> dict[str, float]:
    url = pg.database()
    port = free_port()
    proc = serve(url, models, port, workers)
    try:
        asyncio.run(burst(port, 32, 200))  # warm-up: every worker's pool and model
        result, acked = asyncio.run(burst(port, 32, requests))
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    result["stored"] = stored(url, acked)
    result["acked"] = len(acked)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=3000)
    parser.add_argument("--write", action="store_true", help="update docs/benchmarks.md")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-workers-"))
    models, model_label = models_source(work)
    pg = Postgres(work / "pg")
    load = os.getloadavg()[0]
    try:
        results = {n: run(n, pg, models, args.requests) for n in (1, 2)}
    finally:
        pg.stop()
        shutil.rmtree(work, ignore_errors=True)
    rows = "\n".join(
        f"| {n} | {r['n']:.0f} | {r['rps']:.0f} | {r['errors']:.0f} | "
        f"{r['stored']:.0f} of {r['acked']:.0f} |" for n, r in results.items())
    section = f"""{HEADING}

`.venv/bin/python benchmarks/bench_workers.py --requests {args.requests} --write`: POST
/v1/passages from 32 keep-alive clients back to back (after 200 warm-up requests) against
`python -m app.cli serve --workers n` on one PostgreSQL 16 database (pgserver, local socket);
model: {model_label}; {os.cpu_count()} cores ({platform.processor() or platform.machine()}),
the load generator and PostgreSQL on the same cores; 1-minute load average at the start
{load:.1f} (the load generator, PostgreSQL and the
workers share the cores, so the ratio of the rows understates what a core per worker gives).

| workers | requests | passages/s | errors | acknowledged ids stored |
|---|---|---|---|---|
{rows}
"""
    print(section)
    if args.write:
        replace_section(HEADING, section)


if __name__ == "__main__":
    main()
