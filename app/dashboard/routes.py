"""The /dashboard routes: server-rendered pages (Jinja2 templates, SVG charts), the login
form, the static assets and two small read endpoints the pages' script uses."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Annotated, Any, Literal
from urllib.parse import parse_qs, quote, urlparse

from fastapi import APIRouter, Query, Request, Response
from fastapi import Path as PathParam
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse
from fastapi.routing import APIRoute
from fastapi.templating import Jinja2Templates
from pydantic import ValidationError

from app.dashboard import charts, data
from app.dashboard.auth import COOKIE, COOKIE_PATH, ReaderDep, check_key
from app.dashboard.svg import VERDICT_COLOURS, short
from app.deps import RuntimeDep, SessionDep
from app.errors import DomainError, Forbidden, Unauthorized
from app.runtime import Runtime
from app.schemas.bridges import BRIDGE_ID_PATTERN
from app.schemas.exceedance import ExceedanceIn
from app.schemas.passages import PASSAGE_ID_PATTERN
from app.schemas.reliability import ReliabilityIn, ReliabilityOut, SpeedLimitsOut
from app.services import passages as passage_service
from app.services import retrain as retrain_service
from app.services.exceedance import compute as compute_exceedance
from app.services.reliability import compute_reliability, compute_speed_limits
from app.vocab import OutputName

HERE = Path(__file__).resolve().parent
STATIC_DIR = HERE / "static"
#: The assets the pages load, all served from here (no other host).
STATIC_FILES = {"dashboard.css": "text/css", "dashboard.js": "text/javascript",
                "favicon.svg": "image/svg+xml"}
#: Every dashboard answer: nothing but this origin may be loaded, framed or posted to.
SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'none'; script-src 'self'; style-src 'self'; "
    "img-src 'self' data:; connect-src 'self'; form-action 'self'; frame-ancestors 'none'; "
    "base-uri 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "same-origin",  # a form of ours still sends its real Origin
    "Cache-Control": "no-store",
}
#: Seconds a browser may reuse a static asset without asking again.
STATIC_MAX_AGE_S = 300
#: Train passages a year behind the bridge page's one-year reliability (100 a day).
PASSAGES_PER_YEAR = 36_500.0
#: Active job states (polled by the page).
ACTIVE_JOBS = ("queued", "running")

templates = Jinja2Templates(directory=HERE / "templates")
templates.env.globals.update(colours=VERDICT_COLOURS, short=short)
templates.env.filters["num"] = lambda v, digits=4: (
    "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v))
    else f"{v:.{digits}g}" if isinstance(v, int | float) else str(v))


def _base(request: Request) -> str:
    return str(request.scope.get("root_path", "")).rstrip("/") + "/dashboard"


def _error_page(request: Request, status: int, title: str, detail: str) -> HTMLResponse:
    return templates.TemplateResponse(request, "error.html", {
        "base": _base(request), "title": title, "detail": detail}, status_code=status)


class DashboardRoute(APIRoute):
    """A dashboard route: errors become HTML pages (a missing key the login form) and every
    answer gets :data:`SECURITY_HEADERS`."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def route(request: Request) -> Response:
            wants_html = not request.url.path.endswith(".json") and "fragment" not in (
                request.url.path)
            try:
                response = await handler(request)
            except Unauthorized as exc:
                if wants_html:
                    target = quote(request.url.path + (f"?{request.url.query}"
                                                       if request.url.query else ""), safe="")
                    response = RedirectResponse(f"{_base(request)}/login?next={target}", 303)
                else:
                    response = JSONResponse({"detail": exc.detail}, 401)
                if request.cookies.get(COOKIE):  # a revoked or unknown stored key: forget it
                    response.delete_cookie(COOKIE, path=COOKIE_PATH)
            except DomainError as exc:
                response = _error_page(request, exc.status_code, type(exc).__name__, exc.detail)
            except RequestValidationError as exc:
                detail = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}"
                                   for e in exc.errors())
                response = _error_page(request, 422, "Invalid request", detail)
            response.headers.update(SECURITY_HEADERS)
            if request.url.path.startswith(f"{_base(request)}/static/"):
                response.headers["Cache-Control"] = f"public, max-age={STATIC_MAX_AGE_S}"
            return response

        return route


router = APIRouter(prefix="/dashboard", route_class=DashboardRoute, include_in_schema=False)
BridgeId = Annotated[str, PathParam(pattern=BRIDGE_ID_PATTERN)]
RangeName = Literal["1h", "24h", "7d", "30d", "all"]


@router.get("/static/{name}")
def static(name: str) -> Response:
    """A dashboard asset (style sheet, script, icon)."""
    if name not in STATIC_FILES:
        return Response(status_code=404)
    return FileResponse(STATIC_DIR / name, media_type=STATIC_FILES[name])


def _safe_next(target: str | None) -> str:
    """Where to go after login: a /dashboard path of this site, else the fleet page."""
    if target and target.startswith("/dashboard") and "//" not in target and "\\" not in target:
        return target
    return "/dashboard"


@router.get("/login")
def login_form(request: Request, next: str | None = None) -> HTMLResponse:
    """The login form (an API key with the ``read`` scope)."""
    return templates.TemplateResponse(request, "login.html", {
        "base": _base(request), "next": _safe_next(next), "error": None})


@router.post("/login")
async def login(request: Request, rt: RuntimeDep) -> Response:
    """Check the key of the form; if it may read, keep it in the dashboard cookie. A form
    posted from another site's page (its ``Origin`` not this server) is refused (403)."""
    origin = request.headers.get("origin")
    if origin is not None and urlparse(origin).netloc != request.url.netloc:  # "null" too
        return _error_page(request, 403, "Forbidden", "log in from this server's own page")
    form = parse_qs((await request.body()).decode("utf-8", "replace"))
    key = (form.get("key") or [""])[0].strip()
    target = _safe_next((form.get("next") or [""])[0])
    error = None
    if not key:
        error = "Enter an API key."
    else:
        try:
            await check_key(rt, key)
        except (Unauthorized, Forbidden) as exc:
            error = exc.detail
    if error is not None:
        return templates.TemplateResponse(request, "login.html", {
            "base": _base(request), "next": target, "error": error}, status_code=401)
    response = RedirectResponse(str(request.scope.get("root_path", "")).rstrip("/") + target,
                                303)
    response.set_cookie(COOKIE, key, httponly=True, samesite="strict", path=COOKIE_PATH,
                        secure=request.url.scheme == "https")
    return response


@router.post("/logout")
def logout(request: Request) -> Response:
    """Forget the dashboard cookie."""
    response = RedirectResponse(f"{_base(request)}/login", 303)
    response.delete_cookie(COOKIE, path=COOKIE_PATH)
    return response


@router.get("")
def fleet_page(request: Request, session: SessionDep, rt: RuntimeDep, _: ReaderDep
               ) -> HTMLResponse:
    """Fleet: every bridge, its state, model, last passage, worst utilisations, alerts."""
    rows = data.fleet(session, rt)
    warning = rt.settings.warning_utilisation

    def verdict(p: dict[str, Any] | None) -> str:
        return data.utilisation_verdict(p["max_utilisation"] if p else None, warning)

    chart = charts.fleet_worst([
        (r.bridge.id, r.worst_last["max_utilisation"] if r.worst_last else None,
         verdict(r.worst_last)) for r in rows])
    return templates.TemplateResponse(request, "fleet.html", {
        "base": _base(request), "page": "fleet", "rows": rows, "chart": chart,
        "verdict": verdict, "metrics": data.output_metrics, "last_n": data.FLEET_LAST_N})


@router.get("/bridges/{bridge_id}")
def bridge_page(request: Request, bridge_id: BridgeId, session: SessionDep, rt: RuntimeDep,
                _: ReaderDep, range: RangeName = "all") -> HTMLResponse:
    """A bridge: utilisation over time, measured against predicted, drift, learnt
    stiffness, the model card; reliability is loaded by the page from the fragment route.

    ``Server-Timing`` gives the milliseconds spent reading the passages and building the page.
    """
    start = time.perf_counter()
    view = data.bridge_view(session, rt, bridge_id, range)
    warning = rt.settings.warning_utilisation
    state = view.state.value
    response = templates.TemplateResponse(request, "bridge.html", {
        "base": _base(request), "page": "bridge", "view": view, "ranges": list(data.RANGES),
        "max_plotted": data.MAX_PLOTTED, "warning": warning,
        "utilisation": charts.utilisation_over_time(view.passages, warning),
        "measured": charts.measured_vs_predicted(view.passages),
        "drift": charts.drift(state) if state is not None else None,
        "stiffness": charts.stiffness(state, view.history) if state is not None else None,
        "metrics": data.output_metrics(view.model) if view.model else {},
        "open_alerts": [a for a in view.alerts if a.status == "open"],
        "last": view.passages[-1] if view.passages else None,
        "reliability_request": _reliability_request(rt, bridge_id).model_dump_json(),
    })
    response.headers["Server-Timing"] = (f"passages;dur={view.read_s * 1e3:.1f}, "
                                         f"page;dur={(time.perf_counter() - start) * 1e3:.1f}")
    return response


def _reliability_request(rt: Runtime, bridge_id: str) -> ReliabilityIn:
    """The one-year reliability query of the bridge page (``POST /v1/reliability``), within
    this server's MAX_EXCEEDANCE_SAMPLES."""
    budget = min(ReliabilityIn.model_fields["max_evaluations"].default,
                 rt.settings.max_exceedance_samples)
    return ReliabilityIn(bridge_id=bridge_id, criterion="all", max_evaluations=budget,
                         passages_per_year=PASSAGES_PER_YEAR, years=1.0, seed=0)


async def _reliability(request: Request, rt: Runtime, bridge_id: str
                       ) -> tuple[ReliabilityOut, SpeedLimitsOut]:
    """Both reliability answers of a bridge, kept per app until the bridge record or its
    active model changes (each takes seconds)."""
    bridge = rt.bridge(bridge_id)
    key = (bridge.updated_at, bridge.active_model_version)
    cache: dict[str, tuple[Any, tuple[ReliabilityOut, SpeedLimitsOut]]] = getattr(
        request.app.state, "dashboard_reliability", {})
    request.app.state.dashboard_reliability = cache
    hit = cache.get(bridge_id)
    if hit is not None and hit[0] == key:
        return hit[1]
    result, speeds = await asyncio.gather(
        rt.run_query(compute_reliability, rt, _reliability_request(rt, bridge_id)),
        rt.run_query(compute_speed_limits, rt, bridge_id, PASSAGES_PER_YEAR))
    cache[bridge_id] = (key, (result, speeds))
    return result, speeds


@router.get("/bridges/{bridge_id}/fragment/reliability")
async def reliability_fragment(request: Request, bridge_id: BridgeId, rt: RuntimeDep,
                               _: ReaderDep) -> HTMLResponse:
    """The bridge page's reliability section: one-year beta per criterion against its target
    and the speed-restriction curve (an HTML fragment; its absence is said in it)."""
    try:
        result, speeds = await _reliability(request, rt, bridge_id)
    except DomainError as exc:
        return templates.TemplateResponse(request, "reliability.html", {
            "missing": exc.detail, "result": None})
    return templates.TemplateResponse(request, "reliability.html", {
        "missing": None, "result": result, "speeds": speeds,
        "chart": charts.reliability(result), "curve": charts.speed_curve(speeds),
        "per_year": PASSAGES_PER_YEAR})


@router.get("/passages/{passage_id}")
def passage_page(request: Request, passage_id: Annotated[str, PathParam(
        pattern=PASSAGE_ID_PATTERN)], session: SessionDep, rt: RuntimeDep, _: ReaderDep
                 ) -> HTMLResponse:
    """One passage: inputs, responses with interval and limit, utilisation bars, warnings."""
    passage = passage_service.get(session, passage_id)
    warning = rt.settings.warning_utilisation
    return templates.TemplateResponse(request, "passage.html", {
        "base": _base(request), "page": "passage", "p": passage, "warning": warning,
        "chart": charts.passage_utilisation(passage, warning)})


@router.get("/models")
def models_page(request: Request, session: SessionDep, rt: RuntimeDep, _: ReaderDep
                ) -> HTMLResponse:
    """Every bridge's versions with their metrics side by side; retrain jobs with progress."""
    bridges = []
    for bridge, versions in data.models_by_bridge(session, rt):
        metrics = {m.version: data.output_metrics(m) for m in versions}
        bridges.append((bridge, versions, metrics, charts.model_skill(versions, metrics)))
    jobs = retrain_service.list_jobs(session, None, None, 50)
    return templates.TemplateResponse(request, "models.html", {
        "base": _base(request), "page": "models", "bridges": bridges, "jobs": jobs,
        "polling": any(j.status in ACTIVE_JOBS for j in jobs)})


@router.get("/jobs.json")
def jobs_json(session: SessionDep, _: ReaderDep) -> list[dict[str, Any]]:
    """Status and progress of the newest 50 retrain jobs (the models page polls it)."""
    return [{"id": j.id, "status": j.status, "progress": j.progress, "message": j.message,
             "version": j.version} for j in retrain_service.list_jobs(session, None, None, 50)]


@router.get("/query")
async def query_page(
    request: Request, rt: RuntimeDep, _: ReaderDep,
    bridge_id: Annotated[str | None, Query(pattern=BRIDGE_ID_PATTERN)] = None,
    response: OutputName = "max_midspan_displacement_m",
    n_samples: Annotated[int, Query(ge=1000, le=50_000_000)] = 200_000,
    seed: Annotated[int | None, Query(ge=0, le=2**63 - 1)] = 0,
    limit: Annotated[float | None, Query(gt=0, le=1e6)] = None,
    scatter: bool = True,
) -> HTMLResponse:
    """The exceedance form; with a bridge, the answer of ``POST /v1/exceedance`` for the
    form's values: probability, interval, histogram with the limit."""
    context: dict[str, Any] = {
        "base": _base(request), "page": "query", "bridges": sorted(rt.bridges),
        "outputs": list(OutputName.__args__), "form": {  # type: ignore[attr-defined]
            "bridge_id": bridge_id, "response": response, "n_samples": n_samples,
            "seed": seed, "limit": limit, "scatter": scatter},
        "result": None, "error": None, "request_json": None}
    if bridge_id is not None:
        try:
            req = ExceedanceIn(bridge_id=bridge_id, response=response, n_samples=n_samples,
                               seed=seed, limit=limit, include_irregularity_scatter=scatter)
            result = await rt.run_query(compute_exceedance, rt, req)
        except ValidationError as exc:
            context["error"] = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}"
                                         for e in exc.errors())
        except DomainError as exc:
            context["error"] = exc.detail
        else:
            context.update(result=result, chart=charts.exceedance(result),
                           request_json=req.model_dump_json(exclude_none=True))
    return await run_in_threadpool(templates.TemplateResponse, request, "query.html", context)
