"""Application factory: ``create_app()`` and the module-level ``app``."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI

from app import __doc__ as app_doc
from app import dashboard
from app.db import make_engine, make_sessionmaker, migrate, startup_lock
from app.deps import ReadScope, document_open_access
from app.docs_ui import install_docs
from app.errors import UnhandledErrors, install_error_handlers
from app.follower import follow
from app.jobs import JobRunner
from app.limits_middleware import BodySizeLimit
from app.memory import limit_arenas
from app.metrics import AppMetrics, RequestMetrics
from app.metrics import router as metrics_router
from app.monitoring.cusum import CusumParams
from app.monitoring.monitor import Monitor
from app.observability import RequestContext
from app.query_params import refuse_unknown_query_parameters
from app.revision import current
from app.routers import (
    admin,
    bridges,
    exceedance,
    health,
    keys,
    models,
    monitoring,
    passages,
    reliability,
)
from app.runtime import Runtime
from app.schemas.common import document_problems, error_responses
from app.schemas.exceedance import document_sample_cap
from app.services import bridges as bridge_service
from app.services import models as model_service
from app.services import retrain as retrain_service
from app.settings import Settings, get_settings
from app.writer import PassageWriter

log = logging.getLogger(__name__)


def bootstrap(settings: Settings) -> Runtime:
    """Migrate the database, register bridges and models, load active models."""
    limit_arenas()
    with startup_lock(settings.database_url):  # workers started together take turns
        return _bootstrap(settings)


def _bootstrap(settings: Settings) -> Runtime:
    migrate(settings.database_url)
    engine = make_engine(settings.database_url)
    sessions = make_sessionmaker(engine)
    monitor = Monitor(engine, CusumParams(settings.drift_reference, settings.drift_threshold,
                                          clip=settings.anomaly_z))
    rt = Runtime(
        settings=settings,
        engine=engine,
        sessions=sessions,
        writer=PassageWriter(engine, settings.group_commit_max_rows, monitor),
        monitor=monitor,
        jobs=JobRunner(settings.retrain_target, settings.database_url),
        exceedance_slots=asyncio.Semaphore(settings.max_concurrent_exceedance),
    )
    with sessions() as session:
        if settings.register_default_bridge:
            bridge_service.ensure_default(session)
        stale = retrain_service.fail_active(session, "service stopped while the job was active")
        if stale:
            log.warning("marked %d interrupted retrain job(s) failed", stale)
        bridge_service.refresh_cache(session, rt)
        retrain_service.discard_all_unregistered(session, settings)
        for root in retrain_service.model_dirs(settings):  # shipped, then retrained versions
            if root.is_dir():
                model_service.scan(session, root)
        rt.revision = current(session)  # read before the caches: a later change is followed
        model_service.load_active(session, rt)
        bridge_service.refresh_cache(session, rt)
    active = {b: m for b in rt.bridges if (m := rt.models.peek(b)) is not None}
    monitor.load(active, {b: bridge_service.noise_of(rt.bridges[b]) for b in active})
    return rt


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    """Open the database and load models at start; drain the writer at stop."""
    rt = bootstrap(app.state.settings)
    rt.writer.metrics = app.state.metrics.writer
    app.state.metrics.database.engine = rt.engine
    rt.jobs.bind(asyncio.get_running_loop())
    rt.writer.start()
    app.state.runtime = rt
    following = asyncio.create_task(follow(rt, rt.settings.revision_poll_s))
    try:
        yield
    finally:
        following.cancel()
        rt.writer.stop()
        rt.monitor.checkpoint_all()
        cut = rt.jobs.shutdown()
        if cut:
            with rt.sessions() as session:
                retrain_service.fail_active(session, "service stopped during the job", cut)
        rt.engine.dispose()
        app.state.metrics.process_stopped()


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the FastAPI application (settings default to the environment)."""
    settings = settings or get_settings()
    app = FastAPI(
        title="bridgesafe",
        version="0.1.0",
        description=(app_doc or "")
        + " Predicts train-bridge responses with ONNX surrogates, checks code limits, "
        "logs every passage durably, answers Monte-Carlo exceedance queries and reliability "
        "analyses (FORM/SORM, importance sampling, subset simulation, EN 1990 targets). "
        "SI units, the unit in each field name. Errors are RFC 9457 problems "
        '(application/problem+json): {"type", "title", "status", "detail", "instance", '
        '"error"} plus "fields" [{"field", "message"}] for invalid input; "error" is the '
        "machine code, type https://bridgesafe.example/problems/<error>. Unknown query "
        "parameters are refused (422).",
        lifespan=lifespan,
        dependencies=[Depends(refuse_unknown_query_parameters)],
        docs_url=None,  # served by app.docs_ui with local assets
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.metrics = AppMetrics()
    install_error_handlers(app)
    document_problems(app)
    document_open_access(app, settings)
    document_sample_cap(app, settings.max_exceedance_samples)
    install_docs(app)
    app.include_router(dashboard.router)  # /dashboard pages (docs/dashboard.md)
    for module in (health, bridges, models, passages, monitoring, exceedance, reliability, admin,
                   keys):
        app.include_router(module.router)
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_body_bytes)
    app.add_middleware(UnhandledErrors)  # a 500 problem, the connection kept usable
    app.include_router(metrics_router, dependencies=[ReadScope],
                       responses=error_responses(401, 403))
    app.add_middleware(RequestMetrics, metrics=app.state.metrics)
    app.add_middleware(RequestContext)  # outermost: ids and logs every answer, 413s too
    return app


app = create_app()
