"""Every process follows the database: it polls the service revision (app.revision) and, when
it moved, reloads the bridge records and loads the active model each bridge records.

The database is the one source of truth: a bridge created or updated, a state adopted or a
model activated through any worker process is served by every process within one poll
interval plus the time to load a model.
"""

from __future__ import annotations

import asyncio
import logging

from fastapi.concurrency import run_in_threadpool

from app.errors import InvalidModel
from app.repositories import bridges as bridge_repo
from app.repositories import models as model_repo
from app.revision import current
from app.runtime import Runtime
from app.services.bridges import to_out
from app.services.models import load_verified

log = logging.getLogger(__name__)


def sync(rt: Runtime) -> bool:
    """Reload the caches of ``rt`` if the revision moved since the last call; returns whether
    it did.

    The revision is read before the records, so a change committed meanwhile is picked up by
    the next call; :attr:`Runtime.cache_lock` keeps a change this process commits meanwhile
    from being overwritten by the older records.
    """
    with rt.cache_lock, rt.sessions() as session:
        revision = current(session)
        if revision == rt.revision:
            return False
        bridges = bridge_repo.all_rows(session)
        for bridge in bridges:
            version = bridge.active_model_version
            loaded = rt.models.peek(bridge.id)
            if version is None or (loaded is not None and loaded.version == version):
                continue
            row = model_repo.get(session, bridge.id, version)
            if row is None:
                continue
            try:
                with rt.models.activation_lock:
                    rt.models.swap(load_verified(row, rt.settings.onnx_threads))
            except InvalidModel as exc:  # the old model keeps serving here
                log.error("cannot follow the activation of %s/%s: %s", bridge.id, version,
                          exc.detail)
        rt.bridges = {row.id: to_out(row) for row in bridges}
        rt.revision = revision
    return True


async def follow(rt: Runtime, interval_s: float) -> None:
    """Call :func:`sync` every ``interval_s`` seconds until cancelled (database errors are
    logged and retried at the next poll)."""
    while True:
        await asyncio.sleep(interval_s)
        try:
            await run_in_threadpool(sync, rt)
        except Exception:
            log.exception("following the service revision failed")
