"""What the dashboard pages show, read through the same service functions as the /v1 API.

Every passage the dashboard reads goes through :func:`read_passages` (one place to switch to
a faster column read); everything else comes from ``app.services`` and the
:class:`~app.runtime.Runtime` caches exactly as the routers use them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy.orm import Session

from app.errors import DomainError
from app.orm import utcnow
from app.runtime import Runtime
from app.schemas.bridges import BridgeOut
from app.schemas.models import ModelOut
from app.schemas.monitoring import AlertOut, ParameterEstimate, StateOut
from app.services import models as model_service
from app.services import monitoring as monitoring_service
from app.services import passages as passage_service

#: Most passages one listing page of the service returns.
PAGE_ROWS = 1000
#: Passages behind the fleet's "worst utilisation over the last N passages".
FLEET_LAST_N = 1000
#: Most passages the bridge page plots (the newest of the chosen time range).
MAX_PLOTTED = 1000
#: Most passages read for the fleet's "worst over the last 24 h".
MAX_WINDOW_READ = 50_000
#: Time ranges of the bridge page (query ``range``): hours, ``None`` for all.
RANGES: dict[str, float | None] = {"1h": 1, "24h": 24, "7d": 168, "30d": 720, "all": None}


def read_passages(session: Session, bridge_id: str, limit: int,
                  since: datetime | None = None) -> tuple[list[dict[str, Any]], bool]:
    """The newest ``limit`` stored passages of a bridge (``passed_at >= since`` if given),
    newest first (storage order), as the stored PassageOut JSON of ``GET /v1/passages``, and
    whether more (older) ones match.

    The dashboard's only passage read (through ``app.services.passages.page``).
    """
    out: list[dict[str, Any]] = []
    cursor = None
    while len(out) < limit:
        items, cursor = passage_service.page(session, bridge_id, since, None, None, cursor,
                                             min(PAGE_ROWS, limit - len(out)), "desc")
        out += items
        if cursor is None:
            break
    return out, cursor is not None


def passed_at(passage: dict[str, Any]) -> datetime:
    """The passage's time (UTC)."""
    return datetime.fromisoformat(passage["passed_at"])


def worst(passages: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The passage with the largest ``max_utilisation`` (None if none has one)."""
    rated = [p for p in passages if p.get("max_utilisation") is not None]
    return max(rated, key=lambda p: p["max_utilisation"]) if rated else None


def utilisation_verdict(utilisation: float | None, warning: float) -> str:
    """Colour class of a utilisation: pass below ``warning``, warning below 1, fail from 1."""
    if utilisation is None or not math.isfinite(utilisation):
        return "unknown"
    return "pass" if utilisation < warning else "warning" if utilisation < 1 else "fail"


@dataclass
class FleetRow:
    """One bridge of the fleet page."""

    bridge: BridgeOut
    model: ModelOut | None
    last: dict[str, Any] | None
    worst_24h: dict[str, Any] | None
    n_24h: int
    worst_last: dict[str, Any] | None
    n_last: int
    open_alerts: list[AlertOut]


def active_model(session: Session, rt: Runtime, bridge: BridgeOut) -> ModelOut | None:
    """The bridge's active version with its card (``GET /v1/bridges/{id}/models/{v}``)."""
    if bridge.active_model_version is None:
        return None
    try:
        return model_service.get_model(session, rt, bridge.id, bridge.active_model_version)
    except DomainError:
        return None


def fleet(session: Session, rt: Runtime) -> list[FleetRow]:
    """Every bridge with its active model, last passage, worst utilisations and open alerts."""
    rows = []
    since = utcnow() - timedelta(hours=24)
    for bridge in sorted(rt.bridges.values(), key=lambda b: b.id):
        recent, _ = read_passages(session, bridge.id, FLEET_LAST_N)
        window, _ = read_passages(session, bridge.id, MAX_WINDOW_READ, since=since)
        rows.append(FleetRow(
            bridge=bridge, model=active_model(session, rt, bridge),
            last=recent[0] if recent else None,
            worst_24h=worst(window), n_24h=len(window),
            worst_last=worst(recent), n_last=len(recent),
            open_alerts=monitoring_service.alerts(session, rt, bridge.id, "open")))
    return rows


@dataclass
class Section:
    """A page section's data, or why it has none (``missing``)."""

    value: Any = None
    missing: str | None = None


def learnt_state(session: Session, rt: Runtime, bridge_id: str) -> Section:
    """``GET /v1/bridges/{id}/state``, or why there is none (no model, no E/damping)."""
    try:
        value: StateOut = monitoring_service.state(session, rt, bridge_id)
    except DomainError as exc:
        return Section(missing=exc.detail)
    return Section(value)


def state_history(rt: Runtime, bridge_id: str) -> list[tuple[int, ParameterEstimate]]:
    """E learnt from the first n measured passages of the epoch, for a dozen n (empty where
    no state is learnt)."""
    try:
        return monitoring_service.state_history(rt, bridge_id)
    except DomainError:
        return []


@dataclass
class BridgeView:
    """Everything of the bridge page but the reliability (fetched apart, it takes seconds)."""

    bridge: BridgeOut
    range: str
    passages: list[dict[str, Any]] = field(default_factory=list)
    truncated: bool = False
    model: ModelOut | None = None
    state: Section = field(default_factory=Section)
    #: (passages, E estimate) as the learnt state narrowed (app.services.monitoring).
    history: list[tuple[int, ParameterEstimate]] = field(default_factory=list)
    alerts: list[AlertOut] = field(default_factory=list)
    #: Seconds spent reading the passages (the page's ``Server-Timing``).
    read_s: float = 0.0


def bridge_view(session: Session, rt: Runtime, bridge_id: str, range_: str) -> BridgeView:
    """The bridge page's data: the newest :data:`MAX_PLOTTED` passages of the time range
    (oldest first), the active model, learnt state and alerts.

    Raises
    ------
    NotFound
        Unknown bridge.
    """
    bridge = rt.bridge(bridge_id)
    hours = RANGES[range_]
    since = utcnow() - timedelta(hours=hours) if hours is not None else None
    start = time.perf_counter()
    passages, truncated = read_passages(session, bridge_id, MAX_PLOTTED, since=since)
    read_s = time.perf_counter() - start
    passages = sorted(passages, key=passed_at)
    return BridgeView(bridge=bridge, range=range_, passages=passages, truncated=truncated,
                      model=active_model(session, rt, bridge),
                      state=learnt_state(session, rt, bridge_id),
                      history=state_history(rt, bridge_id),
                      alerts=monitoring_service.alerts(session, rt, bridge_id, None),
                      read_s=read_s)


def criteria(passages: list[dict[str, Any]]) -> list[str]:
    """Response names with a utilisation in any of ``passages``, in first-seen order."""
    names: dict[str, None] = {}
    for p in passages:
        for r in p["responses"]:
            if r.get("utilisation") is not None:
                names.setdefault(r["name"], None)
    return list(names)


def measured_outputs(passages: list[dict[str, Any]]) -> list[str]:
    """Response names measured in any of ``passages``, in first-seen order."""
    names: dict[str, None] = {}
    for p in passages:
        for r in p["responses"]:
            if r.get("measured") is not None:
                names.setdefault(r["name"], None)
    return list(names)


def response(passage: dict[str, Any], name: str) -> dict[str, Any] | None:
    """The passage's response ``name`` (None if the model did not predict it)."""
    return next((r for r in passage["responses"] if r["name"] == name), None)


def models_by_bridge(session: Session, rt: Runtime) -> list[tuple[BridgeOut, list[ModelOut]]]:
    """Every bridge with its registered versions, each with its card (oldest first)."""
    out = []
    for bridge in sorted(rt.bridges.values(), key=lambda b: b.id):
        versions = [model_service.get_model(session, rt, bridge.id, m.version)
                    for m in model_service.list_models(session, rt, bridge.id)]
        out.append((bridge, versions))
    return out


def output_metrics(model: ModelOut) -> dict[str, dict[str, Any]]:
    """Held-out metrics per output of a version's card (``outputs[*].metrics``)."""
    card = model.card or {}
    return {o["name"]: {**o.get("metrics", {}), "surrogate_log_std": o.get("surrogate_log_std")}
            for o in card.get("outputs", [])}
