"""Service benchmark (issue 5): POST /v1/passages latency and throughput, exceedance, RSS.

Starts a real uvicorn (``python -m app.cli serve``) on a free loopback port with a
temporary SQLite database (WAL, synchronous=FULL), then measures with a raw
asyncio HTTP/1.1 load generator (keep-alive connections, minimal parsing, so the
generator costs little of the 2 shared cores):

1. steady 100 req/s open-loop for ``--steady-s`` seconds: p50/p99 latency;
2. 32 concurrent clients as fast as possible for ``--burst-requests`` requests:
   throughput, errors, and every acknowledged id looked up in the database;
3. POST /v1/exceedance with 1e6 samples, end to end;
4. idle RSS of the server process (VmRSS) after start-up and after the load.

Uses the shipped ``models/`` when a version exists, else a stand-in small tanh
network (tests/app/modelfactory.py). Prints a markdown section; ``--write``
appends/replaces the "## Service (issue 5)" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import socket
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from report import replace_section

REPO = Path(__file__).resolve().parents[1]
HEADING = "## Service (issue 5)"


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def rss_mb(pid: int) -> float:
    """Resident set size of ``pid`` in MB (from /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def models_source(work: Path) -> tuple[Path, str]:
    """Shipped models dir if it holds a version, else a stand-in model in ``work``."""
    shipped = REPO / "models"
    if any(shipped.glob("*/*/card.json")):
        return shipped, "shipped models/"
    sys.path.insert(0, str(REPO))
    from tests.app.modelfactory import build_model

    build_model(work / "models")
    return work / "models", "stand-in small tanh network (no shipped model yet)"


class Conn:
    """One keep-alive HTTP/1.1 connection."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer

    @classmethod
    async def open(cls, port: int) -> Conn:
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        return cls(reader, writer)

    async def post(self, path: str, body: bytes) -> tuple[int, bytes]:
        head = (f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                f"Content-Length: {len(body)}\r\n\r\n").encode()
        self.writer.write(head + body)
        raw = await self.reader.readuntil(b"\r\n\r\n")
        status = int(raw[9:12])
        length = 0
        for line in raw.split(b"\r\n"):
            if line[:15].lower() == b"content-length:":
                length = int(line[15:])
        return status, await self.reader.readexactly(length)

    def close(self) -> None:
        self.writer.close()


def passage_body(i: int) -> bytes:
    return json.dumps({"bridge_id": "paper-23m", "speed_kmh": 250.0 + (i % 120)}).encode()


def ack_id(body: bytes) -> str:
    start = body.index(b'"id":"') + 6
    return body[start:body.index(b'"', start)].decode()


async def steady(port: int, rate: float, seconds: float,
                 body: Callable[[int], bytes] = passage_body) -> dict[str, float]:
    """Open-loop arrivals at ``rate`` req/s of request bodies ``body(i)``; returns latency
    percentiles in ms."""
    pool: asyncio.Queue[Conn] = asyncio.Queue()
    for _ in range(16):
        pool.put_nowait(await Conn.open(port))
    lat: list[float] = []
    errors = 0

    async def one(i: int) -> None:
        nonlocal errors
        conn = await pool.get()
        t = time.perf_counter()
        status, _ = await conn.post("/v1/passages", body(i))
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
    return {"n": n, "p50_ms": statistics.median(lat), "p99_ms": q[98], "errors": errors}


async def burst(port: int, clients: int, total: int) -> tuple[dict[str, float], list[str]]:
    """``clients`` connections posting back to back until ``total`` requests are done."""
    conns = [await Conn.open(port) for _ in range(clients)]
    acked: list[str] = []
    errors = 0
    counter = iter(range(total))

    async def client(conn: Conn) -> None:
        nonlocal errors
        for i in counter:
            status, body = await conn.post("/v1/passages", passage_body(i))
            if status == 201:
                acked.append(ack_id(body))
            else:
                errors += 1

    t = time.perf_counter()
    await asyncio.gather(*(client(c) for c in conns))
    elapsed = time.perf_counter() - t
    for c in conns:
        c.close()
    return {"n": total, "rps": total / elapsed, "errors": errors}, acked


async def exceedance(port: int, repeats: int) -> list[float]:
    """End-to-end seconds of 1e6-sample exceedance queries (client clock)."""
    conn = await Conn.open(port)
    body = json.dumps({"bridge_id": "paper-23m", "n_samples": 1_000_000, "seed": 0}).encode()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        status, raw = await conn.post("/v1/exceedance", body)
        times.append(time.perf_counter() - t)
        if status != 200:
            raise RuntimeError(f"exceedance answered {status}: {raw[:300]!r}")
    conn.close()
    return times


def commit_latency_ms(directory: Path, n: int = 200) -> float:
    """Median latency of a bare one-row SQLite commit (WAL, synchronous=FULL) in ``directory``."""
    con = sqlite3.connect(directory / "fsync.db", isolation_level=None)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA synchronous=FULL")
    con.execute("CREATE TABLE t (x TEXT)")
    times = []
    for _ in range(n):
        t = time.perf_counter()
        con.execute("BEGIN")
        con.execute("INSERT INTO t VALUES (?)", ("x" * 1500,))
        con.execute("COMMIT")
        times.append((time.perf_counter() - t) * 1e3)
    con.close()
    return statistics.median(times)


def start_server(db: Path, models: Path, port: int) -> subprocess.Popen[bytes]:
    env = {**os.environ, "DATABASE_URL": f"sqlite:///{db}", "MODELS_DIR": str(models)}
    env.pop("ADMIN_API_KEY", None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(port)],
        cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    import http.client

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=1)
            c.request("GET", "/health/ready")
            if c.getresponse().status == 200:
                return proc
        except OSError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError("server did not become ready in 60 s")


def run(args: argparse.Namespace) -> str:
    work = Path(tempfile.mkdtemp(prefix="bench-service-"))
    models, source = models_source(work)
    db = work / "bench.db"
    fsync_ms = commit_latency_ms(work)
    port = free_port()
    proc = start_server(db, models, port)
    try:
        time.sleep(1.0)
        idle0 = rss_mb(proc.pid)
        steadies, bursts, missing_total = [], [], 0
        for _ in range(args.repeats):
            steadies.append(asyncio.run(steady(port, 100.0, args.steady_s)))
            stats, acked = asyncio.run(burst(port, 32, args.burst_requests))
            with sqlite3.connect(db) as con:
                stored = {r[0] for r in con.execute("SELECT id FROM passages")}
            stats["missing"] = len(set(acked) - stored)
            missing_total += int(stats["missing"])
            bursts.append(stats)
        exc = asyncio.run(exceedance(port, args.exceedance_repeats))
        time.sleep(1.0)
        idle1 = rss_mb(proc.pid)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
    med = statistics.median
    p50 = med(s["p50_ms"] for s in steadies)
    p99 = med(s["p99_ms"] for s in steadies)
    rps = med(b["rps"] for b in bursts)
    errors = sum(int(s["errors"]) for s in steadies) + sum(int(b["errors"]) for b in bursts)
    t_exc = med(exc)

    def ok(flag: bool) -> str:
        return "pass" if flag else "FAIL"

    cmd = "`.venv/bin/python benchmarks/bench_service.py --write`"
    return "\n".join([
        HEADING, "",
        f"Command: {cmd} ({time.strftime('%Y-%m-%d')}, shared 2-core machine, load generator "
        f"on the same machine; uvicorn + uvloop/httptools, one process; SQLite WAL with "
        f"synchronous=FULL and group commit; model: {source}; medians of {args.repeats} "
        f"repeats).", "",
        "| figure | measured | target | verdict |", "|---|---|---|---|",
        f"| POST /v1/passages at 100 req/s, p50 | {p50:.2f} ms | <= 5 ms | {ok(p50 <= 5)} |",
        f"| POST /v1/passages at 100 req/s, p99 | {p99:.2f} ms | <= 20 ms | {ok(p99 <= 20)} |",
        f"| POST /v1/passages, 32 clients ({args.burst_requests} req) | {rps:.0f} req/s "
        f"| >= 500 req/s | {ok(rps >= 500)} |",
        f"| errors (all runs) | {errors} | 0 | {ok(errors == 0)} |",
        f"| acknowledged passages missing from the DB | {missing_total} | 0 "
        f"| {ok(missing_total == 0)} |",
        f"| POST /v1/exceedance, 1e6 samples (median of {len(exc)}) | {t_exc:.3f} s | <= 1 s "
        f"| {ok(t_exc <= 1)} |",
        f"| idle RSS after start-up | {idle0:.0f} MB | <= 200 MB | {ok(idle0 <= 200)} |",
        f"| idle RSS after the load | {idle1:.0f} MB | <= 200 MB | {ok(idle1 <= 200)} |",
        "",
        f"Context: a bare one-row SQLite commit (WAL, synchronous=FULL) on the same disk took "
        f"{fsync_ms:.2f} ms (median of 200) during this run; at 100 req/s every passage gets "
        f"its own commit, so that fsync is the floor of the steady-rate latency. Under the "
        f"32-client load the writer groups many passages per commit. "
        f"Load average during the run: {os.getloadavg()[0]:.1f} (other engineers' jobs share "
        f"the 2 cores).",
        "",
    ])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steady-s", type=float, default=10.0)
    parser.add_argument("--burst-requests", type=int, default=5000)
    parser.add_argument("--exceedance-repeats", type=int, default=5)
    parser.add_argument("--write", action="store_true", help="update docs/benchmarks.md")
    args = parser.parse_args()
    section = run(args)
    print(section)
    if args.write:
        replace_section(HEADING, section)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
