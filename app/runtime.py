"""The per-application runtime: settings, database, caches, writer and job runner.

The caches (bridge records, active models) follow the database through the service
revision (app.follower)."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ParamSpec, TypeVar

from fastapi.concurrency import run_in_threadpool
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from app.errors import NotFound
from app.jobs import JobRunner
from app.memory import release_memory
from app.monitoring.monitor import Monitor
from app.registry import ModelRegistry
from app.schemas.bridges import BridgeOut
from app.settings import Settings
from app.writer import PassageWriter

P = ParamSpec("P")
T = TypeVar("T")


@dataclass
class Runtime:
    """Everything a request needs besides its own input (one per app, built by the lifespan)."""

    settings: Settings
    engine: Engine
    sessions: sessionmaker[Session]
    writer: PassageWriter
    monitor: Monitor
    jobs: JobRunner
    models: ModelRegistry = field(default_factory=ModelRegistry)
    bridges: dict[str, BridgeOut] = field(default_factory=dict)
    exceedance_slots: asyncio.Semaphore = field(default_factory=lambda: asyncio.Semaphore(2))
    #: Service revision the caches were loaded at (app.follower); -1 before the first load.
    revision: int = -1
    #: Held from the commit of a cache-changing transaction until its result is cached, and by
    #: the follower while it reloads: a reload never overwrites a newer change of this process.
    cache_lock: threading.RLock = field(default_factory=threading.RLock)

    def bridge(self, bridge_id: str) -> BridgeOut:
        """Cached bridge record.

        Raises
        ------
        NotFound
            Unknown bridge id.
        """
        try:
            return self.bridges[bridge_id]
        except KeyError:
            raise NotFound(f"bridge {bridge_id!r} not found") from None

    async def run_query(self, compute: Callable[P, T], *args: P.args, **kwargs: P.kwargs) -> T:
        """Run a sampling query off the event loop, at most ``exceedance_slots`` at once,
        then give the freed heap back to the OS."""
        async with self.exceedance_slots:
            try:
                return await run_in_threadpool(compute, *args, **kwargs)
            finally:
                await run_in_threadpool(release_memory)
