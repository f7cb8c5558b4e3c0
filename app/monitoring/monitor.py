"""The service's monitoring state: drift tests, open alerts and each bridge's learnt state.

Consistency with the passage log: the passage writer (:mod:`app.writer`) holds
:attr:`Monitor.lock` while it commits; in the same transaction as the passages it steps the
drift tests (:meth:`Monitor.stage`) and stores their statistics and any alert, and only after
the commit it adds the passages' likelihood sums to memory (:meth:`Monitor.apply`). The sums
are checkpointed every ``checkpoint_every`` passages and at shutdown; at start-up the passages
stored after a bridge's checkpoint are replayed, so a crash loses nothing acknowledged.

Several processes on one database: the drift tests and open alerts live only in the database;
:meth:`Monitor.stage` reads the bridge's drift-test rows with a row lock (``SELECT ... FOR
UPDATE`` on PostgreSQL; SQLite's single writer serialises anyway), so the writers of all
processes step one CUSUM per output in commit order. The likelihood sums are per process
(docs/service.md, "Several workers"): each process learns from the passages it stored.

A bridge's accumulated likelihood (its *epoch*) restarts when a state is adopted and when
the first passage of a newly activated model arrives (the sums belong to one model).
"""

from __future__ import annotations

import logging
import threading
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

import numpy as np
from sqlalchemy import Connection, Engine

from app.monitoring import posterior
from app.monitoring.cusum import CusumParams, CusumState, step
from app.monitoring.posterior import STATE_FEATURES, StateGrid
from app.monitoring.residuals import SensorNoise
from app.orm import utcnow
from app.passage_store import answers
from app.repositories import monitoring as repo
from app.surrogate import Surrogate

log = logging.getLogger(__name__)

#: Passages between two checkpoints of a bridge's likelihood sums.
CHECKPOINT_EVERY = 50

@dataclass(frozen=True)
class Residuals:
    """The z of one monitored passage, per measured output."""

    bridge_id: str
    passage_id: str
    passed_at: datetime
    z: dict[str, float]


@dataclass
class Likelihood:
    """Likelihood sums of ``n_passages`` passages of one bridge under one model version."""

    bridge_id: str
    model_version: str
    n_passages: int = 0
    sums: dict[str, np.ndarray] = field(default_factory=dict)

    def of(self, output: str, shape: tuple[int, ...]) -> np.ndarray:
        """The ``(3, n_e, n_damping)`` sums of ``output`` (zeros at first)."""
        if output not in self.sums:
            self.sums[output] = np.zeros(shape)
        return self.sums[output]

    def merge(self, other: Likelihood) -> None:
        """Add another batch of the same bridge and model version."""
        for output, sums in other.sums.items():
            self.of(output, sums.shape)[...] += sums
        self.n_passages += other.n_passages


@dataclass
class Batch:
    """What one request brings to the monitor: residuals in passage order, summed sums."""

    residuals: list[Residuals] = field(default_factory=list)
    likelihoods: dict[str, Likelihood] = field(default_factory=dict)


@dataclass
class Epoch:
    """A bridge's accumulated likelihood since its epoch started."""

    likelihood: Likelihood
    started_at: datetime
    updated_at: datetime | None = None
    since_checkpoint: int = 0


@dataclass(frozen=True)
class Staged:
    """Changes a transaction made, applied to memory once it committed."""

    drift_keys: set[tuple[str, str]]
    likelihoods: list[Likelihood]


@dataclass(frozen=True)
class MonitoredPassage:
    """Inputs of one passage to monitor: features (card order) and measured responses."""

    features: Mapping[str, float]
    measured: Mapping[str, float]
    noise: Mapping[str, SensorNoise]


def state_grid(model: Surrogate) -> StateGrid | None:
    """The posterior grid over the model's validated E and damping; ``None`` if the model
    does not take both as features."""
    ranges = {f.name: (f.min, f.max) for f in model.features}
    if not all(name in ranges for name in STATE_FEATURES):
        return None
    return StateGrid.over(ranges["elastic_modulus_pa"], ranges["damping_ratio"])


class Monitor:
    """Drift tests, open alerts and learnt states of every bridge (one per service).

    Parameters
    ----------
    engine
        Database engine.
    params
        CUSUM reference, threshold and clip.
    checkpoint_every
        Passages between two checkpoints of a bridge's likelihood sums.
    """

    def __init__(self, engine: Engine, params: CusumParams,
                 checkpoint_every: int = CHECKPOINT_EVERY) -> None:
        self.engine = engine
        self.params = params
        self.checkpoint_every = checkpoint_every
        #: Held by the writer during a commit, by adoption and acknowledgement.
        self.lock = threading.RLock()
        self._grids: dict[str, StateGrid | None] = {}
        #: Drift-test rows known to exist (rows are never deleted).
        self._drift_rows: set[tuple[str, str]] = set()
        self._epochs: dict[str, Epoch] = {}

    # --- per-passage work (request threads) -------------------------------------------

    def grid(self, model: Surrogate) -> StateGrid | None:
        """Cached :func:`state_grid` of ``model``."""
        if model.model_id not in self._grids:
            self._grids[model.model_id] = state_grid(model)
        return self._grids[model.model_id]

    def likelihood(self, model: Surrogate, passages: Sequence[MonitoredPassage]) -> Likelihood:
        """Summed likelihood sums of ``passages`` of one bridge under ``model`` (one
        surrogate run over all their coarse grids).

        Raises
        ------
        ValueError
            ``model`` does not take E and damping as features.
        """
        grid = self.grid(model)
        if grid is None:
            raise ValueError(f"model {model.model_id} has no E and damping features")
        out = Likelihood(model.bridge_id, model.version, n_passages=len(passages))
        if not passages:
            return out
        names = [f.name for f in model.features]
        rows = np.vstack([grid.coarse_rows(p.features, names) for p in passages])
        pred = model.predict_bulk(rows, ["log_location", "log_scale_passage"])
        per = len(grid.coarse_e) * len(grid.coarse_damping)
        shape = (len(posterior.SUMS), *grid.shape)
        for i, p in enumerate(passages):
            cols = [model.outputs.index(o) for o in p.measured]
            block = slice(i * per, (i + 1) * per)
            both = grid.refine(np.concatenate([pred["log_location"][block, cols].T,
                                               pred["log_scale_passage"][block, cols].T]))
            mu, sa = both[:len(cols)], both[len(cols):]
            for k, (output, value) in enumerate(p.measured.items()):
                posterior.accumulate(out.of(output, shape), value, mu[k], sa[k],
                                     model.card.output(output).surrogate_log_std,
                                     p.noise[output])
        return out

    # --- the writer's transaction ------------------------------------------------------

    def stage(self, conn: Connection, batches: Sequence[Batch]) -> Staged:
        """Step the drift tests over ``batches`` in order inside the writer's transaction:
        read their rows locked, store their statistics and any alert; memory is untouched
        until :meth:`apply`."""
        keys = {(res.bridge_id, output) for batch in batches for res in batch.residuals
                for output in res.z}
        likelihoods = [lk for batch in batches for lk in batch.likelihoods.values()]
        if not keys:
            return Staged(keys, likelihoods)
        now = utcnow()
        missing = sorted(keys - self._drift_rows)
        if missing:  # a concurrent process may create the same rows: keep either
            repo.add_drift_tests(conn, missing, now)
        bridges = sorted({b for b, _ in keys})
        tests = {(r.bridge_id, r.output): CusumState(r.upper, r.lower, r.n_passages)
                 for r in repo.lock_drift_tests(conn, bridges)}
        open_alerts = repo.open_alert_ids(conn, bridges)
        last_z: dict[tuple[str, str], float] = {}
        for batch in batches:
            for res in batch.residuals:
                for output, z in res.z.items():
                    key = (res.bridge_id, output)
                    state, crossed = step(tests[key], z, self.params)
                    tests[key], last_z[key] = state, z
                    for direction, statistic in crossed:
                        akey = (res.bridge_id, output, direction)
                        alert_id = open_alerts.get(akey)
                        if alert_id is None:
                            alert_id = uuid.uuid4().hex
                            open_alerts[akey] = alert_id
                            repo.raise_alert(conn, {
                                "id": alert_id, "bridge_id": res.bridge_id, "output": output,
                                "direction": direction, "statistic": statistic,
                                "threshold": self.params.threshold,
                                "passage_id": res.passage_id, "passed_at": res.passed_at,
                                "raised_at": now, "n_crossings": 1,
                                "last_passage_id": res.passage_id, "last_crossed_at": now})
                        else:
                            repo.repeat_alert(conn, alert_id, res.passage_id, now)
        repo.store_drift_tests(conn, [
            {"b_bridge": b, "b_output": o, "upper": tests[(b, o)].upper,
             "lower": tests[(b, o)].lower, "n_passages": tests[(b, o)].n_passages,
             "last_z": z, "updated_at": now} for (b, o), z in last_z.items()])
        return Staged(keys, likelihoods)

    def apply(self, staged: Staged) -> None:
        """Make a committed transaction's changes visible; checkpoint bridges that are due."""
        self._drift_rows |= staged.drift_keys
        now = utcnow()
        due = set()
        for lk in staged.likelihoods:
            epoch = self._epochs.get(lk.bridge_id)
            if epoch is None or epoch.likelihood.model_version != lk.model_version:
                epoch = Epoch(Likelihood(lk.bridge_id, lk.model_version), started_at=now)
                self._epochs[lk.bridge_id] = epoch
                due.add(lk.bridge_id)  # a new epoch is stored at once (replay needs it)
            epoch.likelihood.merge(lk)
            epoch.updated_at = now
            epoch.since_checkpoint += lk.n_passages
            if epoch.since_checkpoint >= self.checkpoint_every:
                due.add(lk.bridge_id)
        for bridge_id in due:
            try:
                self.checkpoint(bridge_id)
            except Exception:  # the passages are committed; the next checkpoint retries
                log.exception("checkpoint of the learnt state of %s failed", bridge_id)

    # --- persistence -------------------------------------------------------------------

    def checkpoint(self, bridge_id: str) -> None:
        """Store a bridge's epoch and the last passage ``seq`` it holds."""
        with self.lock, self.engine.begin() as conn:
            epoch = self._epochs[bridge_id]
            _write_epoch(conn, epoch, repo.last_passage_seq(conn, bridge_id))
            epoch.since_checkpoint = 0

    def checkpoint_all(self) -> None:
        """Checkpoint every bridge with passages since its last checkpoint (at shutdown)."""
        with self.lock:
            for bridge_id, epoch in self._epochs.items():
                if epoch.since_checkpoint:
                    self.checkpoint(bridge_id)

    def restart_epoch(self, conn: Connection, bridge_id: str, model_version: str) -> None:
        """Start a new, empty epoch of ``bridge_id`` inside ``conn``'s transaction (the caller
        holds :attr:`lock`); memory follows at once, so commit right after."""
        epoch = Epoch(Likelihood(bridge_id, model_version), started_at=utcnow())
        _write_epoch(conn, epoch, repo.last_passage_seq(conn, bridge_id))
        self._epochs[bridge_id] = epoch

    def load(self, models: Mapping[str, Surrogate],
             noise: Mapping[str, Mapping[str, SensorNoise]]) -> None:
        """Read the epochs; replay passages after each checkpoint.

        ``models`` are the active models by bridge, ``noise`` each bridge's sensor noise.
        """
        with self.lock, self.engine.begin() as conn:
            stored = repo.learnt_states(conn)
        for bridge_id, model in models.items():
            grid = self.grid(model)
            if grid is None:
                continue
            self._resume(bridge_id, model, grid, stored.get(bridge_id), noise[bridge_id])

    def _resume(self, bridge_id: str, model: Surrogate, grid: StateGrid, row: Any,
                noise: Mapping[str, SensorNoise]) -> None:
        shape = (len(posterior.SUMS), *grid.shape)
        if row is None or row.model_version != model.version:
            with self.lock, self.engine.begin() as conn:
                self.restart_epoch(conn, bridge_id, model.version)
            if row is not None:
                log.info("%s: learnt state restarted for model %s", bridge_id, model.model_id)
            after = None if row is None else row.last_seq
        else:
            sums = np.frombuffer(row.accumulators, dtype=np.float64)
            if sums.size != len(row.outputs) * int(np.prod(shape)):
                log.warning("%s: stored learnt state has another grid; restarted", bridge_id)
                with self.lock, self.engine.begin() as conn:
                    self.restart_epoch(conn, bridge_id, model.version)
                return
            sums = sums.reshape(len(row.outputs), *shape)
            lk = Likelihood(bridge_id, row.model_version, row.n_passages,
                            {o: sums[i].copy() for i, o in enumerate(row.outputs)})
            self._epochs[bridge_id] = Epoch(lk, row.started_at, row.updated_at)
            after = row.last_seq
        if after is None:
            return
        replay = self._stored_after(bridge_id, after, model, noise)
        if replay:
            epoch = self._epochs[bridge_id]
            for start in range(0, len(replay), 500):  # bounded memory for a long backlog
                epoch.likelihood.merge(
                    self.likelihood(model, [p for p, _ in replay[start:start + 500]]))
            epoch.updated_at = max(t for _, t in replay)
            self.checkpoint(bridge_id)
            log.info("%s: replayed %d measured passages into the learnt state", bridge_id,
                     len(replay))

    def _stored_after(self, bridge_id: str, seq: int, model: Surrogate,
                      noise: Mapping[str, SensorNoise]
                      ) -> list[tuple[MonitoredPassage, datetime]]:
        return [(p, t) for _, p, t in self.stored_passages(bridge_id, model, noise, seq)]

    def stored_passages(self, bridge_id: str, model: Surrogate,
                        noise: Mapping[str, SensorNoise], after_seq: int,
                        stored_since: datetime | None = None
                        ) -> list[tuple[int, MonitoredPassage, datetime]]:
        """The bridge's stored monitored passages under ``model`` after storage position
        ``after_seq`` (and stored at or after ``stored_since``), in storage order:
        ``(seq, passage, time stored)``."""
        out = []
        with self.engine.connect() as conn:
            stored = repo.monitored_passage_rows(conn, bridge_id, model.version, after_seq,
                                                 stored_since)
            for row, answer in zip(stored, answers(conn, stored), strict=True):
                measured = {r["name"]: r["measured"] for r in answer["responses"]
                            if r.get("measured") is not None}
                out.append((row.seq, MonitoredPassage(answer["inputs"], measured, noise),
                            row.created_at))
        return out

    # --- reads -------------------------------------------------------------------------

    def epoch(self, bridge_id: str) -> Epoch | None:
        """A copy of the bridge's epoch (sums copied), or ``None``."""
        with self.lock:
            epoch = self._epochs.get(bridge_id)
            if epoch is None:
                return None
            lk = epoch.likelihood
            copy = Likelihood(lk.bridge_id, lk.model_version, lk.n_passages,
                              {o: s.copy() for o, s in lk.sums.items()})
            return Epoch(copy, epoch.started_at, epoch.updated_at, epoch.since_checkpoint)

    def drift(self, bridge_id: str) -> list[tuple[str, CusumState, float | None]]:
        """``(output, statistics, last z)`` of each drift test of the bridge, as committed by
        any process."""
        with self.engine.connect() as conn:
            return [(r.output, CusumState(r.upper, r.lower, r.n_passages), r.last_z)
                    for r in repo.drift_tests(conn, bridge_id)]


def _write_epoch(conn: Connection, epoch: Epoch, last_seq: int) -> None:
    lk = epoch.likelihood
    outputs = sorted(lk.sums)
    blob = (np.stack([lk.sums[o] for o in outputs]).astype(np.float64).tobytes()
            if outputs else b"")
    repo.write_learnt_state(conn, lk.bridge_id, {
        "model_version": lk.model_version, "started_at": epoch.started_at,
        "last_seq": last_seq, "n_passages": lk.n_passages, "updated_at": epoch.updated_at,
        "outputs": outputs, "accumulators": blob})
