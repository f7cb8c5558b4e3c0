"""Prometheus metrics of one app: ``GET /metrics`` in the text exposition format.

Every app has its own :class:`CollectorRegistry` (tests build many apps in one process).
Recorded in the process: request latency by route template, method and status class
(:class:`RequestMetrics` middleware), passages committed by bridge and verdict, writer queue
depth and commit latency (:class:`WriterMetrics`, fed by :mod:`app.writer`). Read from the
database at scrape time (:class:`DatabaseCollector`): the active model version per bridge and
the retrain jobs by state, so every worker answers the same.

Several uvicorn workers: when ``PROMETHEUS_MULTIPROC_DIR`` is set (``python -m app.cli serve
--workers N`` sets it to a fresh directory), prometheus-client's multiprocess mode keeps the
samples of every worker in files there and a scrape of any worker sums them (queue depth over
the live workers).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Iterator
from typing import Any

from fastapi import APIRouter, Request, Response
from prometheus_client import (
    CONTENT_TYPE_LATEST,
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    generate_latest,
    multiprocess,
)
from prometheus_client.core import GaugeMetricFamily
from prometheus_client.registry import Collector
from sqlalchemy import Engine
from sqlalchemy.exc import SQLAlchemyError
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.repositories import bridges as bridge_repo
from app.repositories import retrain_jobs as job_repo
from app.schemas.common import error_responses
from app.vocab import JobStatus

log = logging.getLogger(__name__)
PREFIX = "bridgesafe"
#: Request latency buckets, seconds (a probe takes ~1 ms, a 1000-passage batch ~1 s).
LATENCY_BUCKETS_S = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0,
                     10.0, 30.0)
#: Commit latency buckets, seconds (one fsync of the WAL is ~1..20 ms).
COMMIT_BUCKETS_S = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5)
JOB_STATES: tuple[str, ...] = JobStatus.__args__  # type: ignore[attr-defined]
#: Route label of a request that matched no route (raw paths would explode the label set).
UNMATCHED_ROUTE = "<unmatched>"


def multiprocess_dir() -> str | None:
    """prometheus-client's multiprocess directory, when set."""
    return os.environ.get("PROMETHEUS_MULTIPROC_DIR") or None


class DatabaseCollector(Collector):
    """Active model version per bridge and retrain jobs per state, read at scrape time
    (``bridgesafe_database_up`` 0 and neither of them when the database cannot be read)."""

    def __init__(self) -> None:
        self.engine: Engine | None = None

    def collect(self) -> Iterator[GaugeMetricFamily]:
        if self.engine is None:  # before the lifespan opened the database
            return
        up = GaugeMetricFamily(f"{PREFIX}_database_up",
                               "1 when the scrape could read the database, else 0.")
        try:
            with self.engine.connect() as conn:
                active = bridge_repo.active_versions(conn)
                jobs = job_repo.count_by_state(conn)
        except SQLAlchemyError as exc:
            log.warning("metrics: database not readable (%s)", type(exc).__name__)
            up.add_metric([], 0.0)
            yield up
            return
        up.add_metric([], 1.0)
        yield up
        info = GaugeMetricFamily(
            f"{PREFIX}_active_model_info", "Active model version of a bridge (value 1).",
            labels=["bridge", "version"],
        )
        for bridge_id, version in active:
            if version is not None:
                info.add_metric([bridge_id, version], 1.0)
        yield info
        states = GaugeMetricFamily(
            f"{PREFIX}_retrain_jobs", "Retrain jobs in the database by state.", labels=["state"]
        )
        for state in JOB_STATES:
            states.add_metric([state], float(jobs.get(state, 0)))
        yield states


class WriterMetrics:
    """What the passage writer reports: queue depth, commit latency, passages committed."""

    def __init__(self, registry: CollectorRegistry) -> None:
        self.queue_depth = Gauge(
            f"{PREFIX}_writer_queue_depth", "Write requests waiting for the passage writer.",
            registry=registry, multiprocess_mode="livesum",
        )
        self.commit_seconds = Histogram(
            f"{PREFIX}_writer_commit_duration_seconds",
            "Duration of one group commit of the passage writer, seconds.",
            ["outcome"], registry=registry, buckets=COMMIT_BUCKETS_S,
        )
        self.passages = Counter(
            f"{PREFIX}_passages", "Passages committed, by bridge and verdict.",
            ["bridge", "verdict"], registry=registry,
        )

    def queued(self) -> None:
        """One write request entered the queue."""
        self.queue_depth.inc()

    def dequeued(self, n: int) -> None:
        """The writer took ``n`` requests off the queue."""
        self.queue_depth.dec(n)

    def committed(self, seconds: float, rows: list[dict[str, Any]]) -> None:
        """A commit of ``rows`` succeeded after ``seconds``."""
        self.commit_seconds.labels("ok").observe(seconds)
        counts: dict[tuple[str, str], int] = {}
        for row in rows:
            key = (str(row["bridge_id"]), str(row["verdict"]))
            counts[key] = counts.get(key, 0) + 1
        for (bridge_id, verdict), n in counts.items():
            self.passages.labels(bridge_id, verdict).inc(n)

    def failed(self, seconds: float, outcome: str) -> None:
        """A commit failed (``outcome``: ``conflict`` or ``error``) after ``seconds``."""
        self.commit_seconds.labels(outcome).observe(seconds)


class AppMetrics:
    """The registry of one app and everything recorded into it."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry(auto_describe=True)
        self.requests = Histogram(
            f"{PREFIX}_http_request_duration_seconds",
            "HTTP request latency by route template, method and status class, seconds.",
            ["route", "method", "status"], registry=self.registry, buckets=LATENCY_BUCKETS_S,
        )
        self.writer = WriterMetrics(self.registry)
        self.database = DatabaseCollector()

    def exposition(self) -> bytes:
        """The text format: this process's samples, or every worker's in multiprocess mode,
        plus the database gauges."""
        directory = multiprocess_dir()
        if directory is None:
            registry = self.registry
        else:
            registry = CollectorRegistry()
            multiprocess.MultiProcessCollector(registry, path=directory)
        return generate_latest(registry) + generate_latest(_Only(self.database))

    def process_stopped(self) -> None:
        """In multiprocess mode, drop this process's live gauges (its queue depth)."""
        if multiprocess_dir() is not None:
            multiprocess.mark_process_dead(os.getpid())


class _Only(CollectorRegistry):
    """A registry exposing one collector that is not registered anywhere else."""

    def __init__(self, collector: Collector) -> None:
        super().__init__(auto_describe=False)
        self._one = collector

    def collect(self) -> Iterator[Any]:
        yield from self._one.collect()


class RequestMetrics:
    """Pure ASGI middleware observing each request's latency under its route template."""

    def __init__(self, app: ASGIApp, metrics: AppMetrics) -> None:
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.perf_counter()
        status: int | None = None
        failed = False

        async def recording_send(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, recording_send)
        except BaseException:
            failed = True
            raise
        finally:
            if status is None:
                status_class = "5xx" if failed else "none"  # none: the client left first
            else:
                status_class = f"{status // 100}xx"
            route = scope.get("route")
            template = getattr(route, "path", None) or UNMATCHED_ROUTE
            self.metrics.requests.labels(template, scope["method"], status_class).observe(
                time.perf_counter() - started
            )


router = APIRouter(tags=["health"], responses=error_responses(401, 403))


@router.get(
    "/metrics",
    response_class=Response,
    responses={200: {"content": {CONTENT_TYPE_LATEST: {"schema": {"type": "string"}}},
                     "description": "Prometheus text exposition format."}},
)
def metrics(request: Request) -> Response:
    """Prometheus metrics (text format): request latency per route, passages by bridge and
    verdict, active model per bridge, retrain jobs by state, writer queue depth and commit
    latency."""
    app_metrics: AppMetrics = request.app.state.metrics
    return Response(app_metrics.exposition(), media_type=CONTENT_TYPE_LATEST)
