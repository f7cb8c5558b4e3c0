"""Monitoring service: a bridge's learnt state, its adoption, and drift alerts."""

from __future__ import annotations

import threading
import uuid
from dataclasses import dataclass, field
from weakref import WeakKeyDictionary

import numpy as np
from sqlalchemy.orm import Session

from app.audit import audit
from app.errors import Conflict, InvalidInput, NotFound
from app.monitoring import posterior
from app.monitoring.monitor import Epoch, Likelihood, Monitor
from app.monitoring.posterior import StateGrid
from app.orm import AlertRow, BridgeRow, StateAdoptionRow, utcnow
from app.repositories import bridges as bridge_repo
from app.repositories import monitoring as repo
from app.revision import bump
from app.runtime import Runtime
from app.schemas.bridges import BridgeOut, state_std_error
from app.schemas.monitoring import (
    AdoptionOut,
    AlertOut,
    AlertStatus,
    DriftTestOut,
    ParameterEstimate,
    StateOut,
    StateValues,
)
from app.services.bridges import noise_of, to_out
from app.surrogate import Surrogate


def _state_values(bridge: BridgeRow) -> StateValues:
    return StateValues(
        elastic_modulus_pa=bridge.elastic_modulus_pa,
        elastic_modulus_std_pa=bridge.elastic_modulus_std_pa,
        damping_ratio=bridge.damping_ratio,
        damping_ratio_std=bridge.damping_ratio_std,
    )


def _estimates(rt: Runtime, bridge: BridgeOut) -> tuple[dict[str, ParameterEstimate], Epoch]:
    """Posterior and prior summaries of E and damping, and a copy of the bridge's epoch."""
    model = rt.models.get(bridge.id)
    grid = _grid(rt, bridge, model)
    # a bridge whose model was activated after start-up has no epoch before its first passage
    epoch = rt.monitor.epoch(bridge.id) or Epoch(Likelihood(bridge.id, model.version),
                                                 started_at=bridge.updated_at)
    return _estimates_of(bridge, model, grid, epoch.likelihood), epoch


def _grid(rt: Runtime, bridge: BridgeOut, model: Surrogate) -> StateGrid:
    grid = rt.monitor.grid(model)
    if grid is None:
        raise Conflict(f"bridge {bridge.id!r}: model {model.model_id} does not take E and "
                       "damping as features, so no state can be learnt")
    return grid


def _estimates_of(bridge: BridgeOut, model: Surrogate, grid: StateGrid, likelihood: Likelihood
                  ) -> dict[str, ParameterEstimate]:
    """Posterior and prior summaries of E and damping from the likelihood sums of passages."""
    means = (bridge.elastic_modulus_pa, bridge.damping_ratio)
    stds = (bridge.elastic_modulus_std_pa, bridge.damping_ratio_std)
    prior = posterior.log_prior(grid, means, stds)
    log_post = prior.copy()
    for sums in likelihood.sums.values():
        log_post += sums[0]
    weights, prior_weights = posterior.normalised(log_post), posterior.normalised(prior)
    axes = (("elastic_modulus_pa", 1, grid.elastic_modulus_pa),
            ("damping_ratio", 0, grid.damping_ratio))
    stat = {name: posterior.marginal(weights.sum(axis=axis), nodes)
            for name, axis, nodes in axes}
    n = likelihood.n_passages
    floor = np.zeros((2, 2))
    if n:
        at = tuple(int(np.argmin(np.abs(nodes - stat[name].mean))) for name, _, nodes in axes)
        floor = posterior.systematic_covariance(
            {o: sums[1] / n for o, sums in likelihood.sums.items()},
            {o: model.card.output(o).surrogate_log_std for o in likelihood.sums},
            grid, (at[0], at[1]), (stds[0] / means[0], stds[1] / means[1]))
    estimates = {}
    for j, (name, axis, nodes) in enumerate(axes):
        model_error = stat[name].mean * float(np.sqrt(floor[j, j]))
        post = posterior.marginal(
            posterior.widened(weights.sum(axis=axis), nodes, model_error), nodes)
        pri = posterior.marginal(prior_weights.sum(axis=axis), nodes)
        estimates[name] = ParameterEstimate(
            mean=post.mean, std=post.std, ci95=post.ci95, statistical_std=stat[name].std,
            model_error_std=model_error, prior_mean=pri.mean, prior_std=pri.std,
            identified=post.std < posterior.IDENTIFIED_STD_RATIO * pri.std,
            at_domain_boundary=post.at_domain_boundary)
    return estimates


@dataclass
class _History:
    """E learnt from the first n passages of an epoch at n = 1, 2, 5, 10, 20, 50, ...; kept
    per process and extended with the passages stored since (``last_seq``)."""

    key: tuple[object, ...]
    total: Likelihood
    last_seq: int = 0
    points: list[tuple[int, ParameterEstimate]] = field(default_factory=list)


#: Per runtime (its monitor) and bridge.
_histories: WeakKeyDictionary[Monitor, dict[str, _History]] = WeakKeyDictionary()
_histories_lock = threading.Lock()


def _next_mark(n: int) -> int:
    """The smallest of 1, 2, 5, 10, 20, 50, ... above ``n``."""
    decade = 1
    while True:
        for m in (1, 2, 5):
            if m * decade > n:
                return m * decade
        decade *= 10


def state_history(rt: Runtime, bridge_id: str) -> list[tuple[int, ParameterEstimate]]:
    """E learnt from the first n stored measured passages of the current epoch, at n = 1, 2,
    5, 10, 20, 50, ... and at all of them: how the estimate narrowed as passages came in.

    Recomputed from the stored passages as the start-up replay does, once per process and
    then only for the passages stored since; passages archived before that are missing.

    Raises
    ------
    NotFound
        Unknown bridge.
    Conflict
        No active model, or one without E and damping features.
    """
    bridge = rt.bridge(bridge_id)
    model = rt.models.get(bridge_id)
    grid = _grid(rt, bridge, model)
    epoch = rt.monitor.epoch(bridge_id)
    if epoch is None:
        return []
    key = (model.version, epoch.started_at, bridge.updated_at)
    with _histories_lock:
        mine = _histories.setdefault(rt.monitor, {})
        history = mine.get(bridge_id)
        if history is None or history.key != key:
            history = mine[bridge_id] = _History(key, Likelihood(bridge_id, model.version))
        new = rt.monitor.stored_passages(bridge_id, model, noise_of(bridge),
                                         history.last_seq, stored_since=epoch.started_at)
        total, start = history.total, 0
        while start < len(new):
            mark = _next_mark(total.n_passages)
            chunk = new[start:start + mark - total.n_passages]
            total.merge(rt.monitor.likelihood(model, [passage for _, passage, _ in chunk]))
            start += len(chunk)
            if total.n_passages == mark:
                history.points.append(
                    (mark, _estimates_of(bridge, model, grid, total)["elastic_modulus_pa"]))
        if new:
            history.last_seq = new[-1][0]
        out = list(history.points)
        if total.n_passages and (not out or out[-1][0] != total.n_passages):
            out.append((total.n_passages,
                        _estimates_of(bridge, model, grid, total)["elastic_modulus_pa"]))
    return out


def state(session: Session, rt: Runtime, bridge_id: str) -> StateOut:
    """Posterior of E and damping, drift tests, open alerts and adoptions of a bridge.

    Raises
    ------
    NotFound
        Unknown bridge.
    Conflict
        No active model, or one without E and damping features.
    """
    bridge = rt.bridge(bridge_id)
    with rt.monitor.lock:
        estimates, epoch = _estimates(rt, bridge)
        tests = rt.monitor.drift(bridge_id)
    p = rt.monitor.params
    open_alerts = repo.open_alert_count(session, bridge_id)
    adoptions = repo.adoptions(session, bridge_id)
    return StateOut(
        bridge_id=bridge_id,
        model_id=f"{bridge_id}/{epoch.likelihood.model_version}",
        epoch_started_at=epoch.started_at,
        n_passages=epoch.likelihood.n_passages,
        updated_at=epoch.updated_at,
        **estimates,
        drift_tests=[DriftTestOut(output=o, upper=s.upper, lower=s.lower, reference=p.reference,
                                  threshold=p.threshold, n_passages=s.n_passages, last_z=z)
                     for o, s, z in tests],
        open_alerts=open_alerts,
        adoptions=[_adoption_out(a) for a in adoptions],
    )


def _adoption_out(row: StateAdoptionRow) -> AdoptionOut:
    return AdoptionOut(id=row.id, adopted_at=row.adopted_at, model_version=row.model_version,
                       n_passages=row.n_passages, previous=StateValues(**row.previous),
                       adopted=StateValues(**row.adopted), note=row.note)


def adopt(session: Session, rt: Runtime, bridge_id: str, note: str | None) -> AdoptionOut:
    """Make the posterior means and standard deviations the bridge's inspected state; the
    learnt state restarts from it (so no passage counts twice).

    Raises
    ------
    Conflict
        No measured passage since the last adoption (nothing was learnt).
    InvalidInput
        The posterior std is not a valid inspected std (below 0.5 x the mean).
    """
    bridge = rt.bridge(bridge_id)
    with rt.monitor.lock:
        estimates, epoch = _estimates(rt, bridge)
        n_passages = epoch.likelihood.n_passages
        if n_passages == 0:
            raise Conflict(f"bridge {bridge_id!r}: no measured passage since "
                           f"{epoch.started_at.isoformat()}, nothing to adopt")
        e, d = estimates["elastic_modulus_pa"], estimates["damping_ratio"]
        adopted = StateValues(elastic_modulus_pa=e.mean, elastic_modulus_std_pa=e.std,
                              damping_ratio=d.mean, damping_ratio_std=d.std)
        for name, std, mean in (("elastic_modulus_std_pa", e.std, e.mean),
                                ("damping_ratio_std", d.std, d.mean)):
            message = state_std_error(name, std, mean)
            if message is not None:
                raise InvalidInput(f"posterior {name} = {std:.6g}: {message}")
        row = bridge_repo.get(session, bridge_id)
        if row is None:
            raise NotFound(f"bridge {bridge_id!r} not found")
        previous = _state_values(row)
        now = utcnow()
        for name, value in adopted.model_dump().items():
            setattr(row, name, value)
        row.updated_at = now
        adoption = StateAdoptionRow(
            id=uuid.uuid4().hex, bridge_id=bridge_id, adopted_at=now,
            model_version=rt.models.get(bridge_id).version, n_passages=n_passages,
            previous=previous.model_dump(), adopted=adopted.model_dump(), note=note)
        repo.add_adoption(session, adoption)
        rt.monitor.restart_epoch(session.connection(), bridge_id, adoption.model_version)
        bump(session)  # every process reloads the adopted state
        with rt.cache_lock:
            session.commit()
            rt.bridges[bridge_id] = to_out(row)
    audit("state.adopted", bridge_id=bridge_id, adoption_id=adoption.id,
          n_passages=n_passages, previous=adoption.previous, adopted=adoption.adopted)
    return _adoption_out(adoption)


def alerts(session: Session, rt: Runtime, bridge_id: str,
           status: AlertStatus | None) -> list[AlertOut]:
    """Alerts of a bridge, newest first, optionally only ``open`` or ``acknowledged``."""
    rt.bridge(bridge_id)
    return [_alert_out(r) for r in repo.alerts(session, bridge_id, status)]


def _alert_out(row: AlertRow) -> AlertOut:
    return AlertOut(
        id=row.id, bridge_id=row.bridge_id, output=row.output,
        direction=row.direction,
        statistic=row.statistic, threshold=row.threshold, passage_id=row.passage_id,
        passed_at=row.passed_at, raised_at=row.raised_at, n_crossings=row.n_crossings,
        last_passage_id=row.last_passage_id, last_crossed_at=row.last_crossed_at,
        status="open" if row.acknowledged_at is None else "acknowledged",
        acknowledged_at=row.acknowledged_at, acknowledgement_note=row.acknowledgement_note)


def acknowledge(session: Session, rt: Runtime, bridge_id: str, alert_id: str,
                note: str | None) -> AlertOut:
    """Acknowledge an open alert; the drift test's next crossing opens a new one.

    Raises
    ------
    NotFound
        No such alert on the bridge.
    Conflict
        Already acknowledged.
    """
    rt.bridge(bridge_id)
    with rt.monitor.lock:
        row = repo.get_alert(session, alert_id)
        if row is None or row.bridge_id != bridge_id:
            raise NotFound(f"alert {alert_id!r} not found on bridge {bridge_id!r}")
        if row.acknowledged_at is not None:
            raise Conflict(f"alert {alert_id!r} was acknowledged at "
                           f"{row.acknowledged_at.isoformat()}")
        row.acknowledged_at = utcnow()
        row.acknowledgement_note = note
        session.commit()
    audit("alert.acknowledged", bridge_id=bridge_id, alert_id=alert_id, note=note)
    return _alert_out(row)
