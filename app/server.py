"""Running the service under uvicorn: connection limits, header timeout, JSON logs, workers.

uvicorn arms its keep-alive timer only after a response, so a connection that never sends a
request (or sends its headers byte by byte) stays open for ever. :class:`HeaderTimeoutProtocol`
closes a connection whose request headers are not complete ``REQUEST_HEADER_TIMEOUT_S`` after
the connection opened (first request) or after the request's first byte (later requests);
``LIMIT_CONCURRENCY`` caps connections plus in-flight requests per worker (503 beyond).
"""

from __future__ import annotations

import asyncio
import os
import shutil
import tempfile
from pathlib import Path

import uvicorn
from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

from app.observability import log_config
from app.settings import Settings, get_settings


class HeaderTimeoutProtocol(HttpToolsProtocol):
    """uvicorn's httptools protocol with a deadline for each request's headers."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._header_timeout_s = get_settings().request_header_timeout_s
        self._header_timer: asyncio.TimerHandle | None = None

    def _arm_header_timer(self) -> None:
        if self._header_timer is None:
            self._header_timer = self.loop.call_later(
                self._header_timeout_s, self._header_timeout
            )

    def _disarm_header_timer(self) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
            self._header_timer = None

    def _header_timeout(self) -> None:
        self._header_timer = None
        if not self.transport.is_closing():
            self.transport.close()

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._arm_header_timer()

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm_header_timer()
        super().connection_lost(exc)

    def on_message_begin(self) -> None:
        super().on_message_begin()
        self._arm_header_timer()

    def on_headers_complete(self) -> None:
        self._disarm_header_timer()
        super().on_headers_complete()


def _multiprocess_metrics_dir(workers: int) -> None:
    """Empty a configured ``PROMETHEUS_MULTIPROC_DIR`` (a previous run's files would be summed
    in); with several workers and none configured, use a fresh temporary one (prometheus-client's
    multiprocess mode, read by the spawned workers at import)."""
    configured = os.environ.get("PROMETHEUS_MULTIPROC_DIR")
    if configured:
        path = Path(configured)
        path.mkdir(parents=True, exist_ok=True)
        for stale in path.glob("*.db"):
            stale.unlink()
        return
    if workers <= 1:
        return
    path = Path(tempfile.mkdtemp(prefix="bridgesafe-metrics-"))
    os.environ["PROMETHEUS_MULTIPROC_DIR"] = str(path)
    import atexit

    atexit.register(shutil.rmtree, path, ignore_errors=True)


def serve(host: str, port: int, workers: int, settings: Settings | None = None) -> None:
    """Run ``app.main:app`` under uvicorn with ``workers`` processes (1 = in this process)."""
    settings = settings or get_settings()
    _multiprocess_metrics_dir(workers)
    uvicorn.run(
        "app.main:app",
        host=host,
        port=port,
        workers=workers if workers > 1 else None,
        http=HeaderTimeoutProtocol,
        limit_concurrency=settings.limit_concurrency,
        timeout_keep_alive=settings.keep_alive_timeout_s,  # type: ignore[arg-type]
        log_config=log_config(),
        # A worker loading onnxruntime on a busy 2-core machine needs more than uvicorn's 5 s
        # to answer the supervisor's first ping; it is killed as hung otherwise.
        timeout_worker_healthcheck=60,
        access_log=False,
    )
