"""Group commit: one writer thread stores queued passages in shared durable transactions.

A request is acknowledged only after the transaction holding its rows has
committed (SQLite WAL with synchronous=FULL fsyncs the WAL on every commit), so
kill -9 loses no acknowledged passage. Requests that arrive while a commit is in
flight are committed together in the next one, which amortises the fsync. A
unique-index conflict (concurrent idempotent retries) fails only the request
that caused it: the group is bisected and retried.

Measured passages step the drift tests in the same transaction, in commit order, under the
monitor's lock (:mod:`app.monitoring.monitor`).
"""

from __future__ import annotations

import asyncio
import logging
import queue
import threading
import time
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Engine
from sqlalchemy.exc import DBAPIError, IntegrityError

from app import passage_rollup
from app.errors import Conflict, ServiceUnavailable
from app.metrics import WriterMetrics
from app.monitoring.monitor import Batch, Monitor
from app.passage_store import insert_contexts, insert_passages

log = logging.getLogger(__name__)


class DuplicatePassage(Conflict):
    """A concurrent request stored the same ``client_passage_id`` first."""


@dataclass
class _Item:
    rows: list[dict[str, Any]]
    contexts: dict[int, dict[str, Any]]
    monitoring: Batch | None
    loop: asyncio.AbstractEventLoop
    future: asyncio.Future[None]


def _failure_reason(exc: BaseException) -> str:
    """What /health/ready may show of a failed commit: the driver's error class with SQLite's
    message or PostgreSQL's SQLSTATE (e.g. 53100 disk full), never SQL, parameters or hosts."""
    orig = exc.orig if isinstance(exc, DBAPIError) else None
    if orig is None:
        return type(exc).__name__
    sqlstate = getattr(orig, "sqlstate", None)
    if sqlstate:
        return f"{type(orig).__name__} (SQLSTATE {sqlstate})"
    if type(orig).__module__ == "sqlite3":
        return f"{type(orig).__name__}: {orig}"
    return type(orig).__name__


def _settle(future: asyncio.Future[None], exc: BaseException | None) -> None:
    if future.done():
        return
    if exc is None:
        future.set_result(None)
    else:
        future.set_exception(exc)


class PassageWriter:
    """Single writer of the ``passages`` table.

    Parameters
    ----------
    engine
        Database engine.
    max_rows
        Most rows in one transaction.
    monitor
        Drift tests and learnt states the measured passages feed.

    Attributes
    ----------
    metrics
        Queue depth, commit latency and passages counted (None = not recorded).
    last_failure
        Why the last commit failed, or None when it succeeded (readiness reads it).
    """

    def __init__(self, engine: Engine, max_rows: int, monitor: Monitor) -> None:
        self._engine = engine
        self._max_rows = max_rows
        self._monitor = monitor
        self._queue: queue.SimpleQueue[_Item | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="passage-writer", daemon=True)
        self._stored_contexts: set[int] = set()  # committed by this writer (never deleted)
        self.commits = 0
        self.metrics: WriterMetrics | None = None
        self.last_failure: str | None = None

    def start(self) -> None:
        """Start the writer thread."""
        self._thread.start()

    def stop(self) -> None:
        """Commit what is queued, then stop the thread."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()

    async def write(self, rows: list[dict[str, Any]], monitoring: Batch | None = None,
                    contexts: dict[int, dict[str, Any]] | None = None) -> None:
        """Store ``rows`` (app.passage_codec) atomically, with the contexts ``{id: body}``
        they refer to and what they bring to the monitor; returns once they are committed.

        Raises
        ------
        DuplicatePassage
            One of the rows collides with a stored ``(bridge_id, client_passage_id)``.
        """
        loop = asyncio.get_running_loop()
        future: asyncio.Future[None] = loop.create_future()
        if self.metrics is not None:
            self.metrics.queued()
        self._queue.put(_Item(rows, contexts or {}, monitoring, loop, future))
        await future

    def _run(self) -> None:
        while True:
            first = self._queue.get()
            if first is None:
                return
            batch, n_rows, stopping = [first], len(first.rows), False
            while n_rows < self._max_rows:
                try:
                    nxt = self._queue.get_nowait()
                except queue.Empty:
                    break
                if nxt is None:
                    stopping = True
                    break
                batch.append(nxt)
                n_rows += len(nxt.rows)
            if self.metrics is not None:
                self.metrics.dequeued(len(batch))
            self._commit(batch)
            if stopping:
                return

    def _commit(self, batch: list[_Item]) -> None:
        monitoring = [item.monitoring for item in batch if item.monitoring is not None]
        rows = [row for item in batch for row in item.rows]
        contexts = {cid: body for item in batch for cid, body in item.contexts.items()
                    if cid not in self._stored_contexts}
        started = time.perf_counter()
        try:
            with self._monitor.lock if monitoring else nullcontext():
                with self._engine.begin() as conn:
                    insert_contexts(conn, contexts)
                    insert_passages(conn, rows)
                    passage_rollup.add(conn, rows)
                    staged = self._monitor.stage(conn, monitoring) if monitoring else None
                if staged is not None:
                    self._monitor.apply(staged)
            self.commits += 1
            self._stored_contexts.update(contexts)
        except IntegrityError:
            self._observe_failure(started, "conflict", None)
            if len(batch) > 1:  # bisect: one conflicting request costs O(log n) commits
                self._commit(batch[: len(batch) // 2])
                self._commit(batch[len(batch) // 2 :])
                return
            self._resolve(batch, DuplicatePassage("client_passage_id already stored"))
            return
        except Exception as exc:
            log.exception("passage commit failed")
            self._observe_failure(started, "error", _failure_reason(exc))
            self._resolve(
                batch, ServiceUnavailable(f"database write failed ({type(exc).__name__})")
            )
            return
        self.last_failure = None
        if self.metrics is not None:
            self.metrics.committed(time.perf_counter() - started, rows)
        self._resolve(batch, None)

    def _observe_failure(self, started: float, outcome: str, failure: str | None) -> None:
        if failure is not None:
            self.last_failure = failure
        if self.metrics is not None:
            self.metrics.failed(time.perf_counter() - started, outcome)

    @staticmethod
    def _resolve(batch: list[_Item], exc: BaseException | None) -> None:
        for item in batch:
            item.loop.call_soon_threadsafe(_settle, item.future, exc)
