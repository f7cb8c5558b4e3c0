"""Code that runs inside the retrain worker process (spawned; imports simcore lazily)."""

from __future__ import annotations

import importlib
import json
import time
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from sqlalchemy import update

from app.db import make_engine
from app.orm import JobRow, utcnow

#: Minimum time between two progress writes to the database, s.
PROGRESS_INTERVAL_S = 0.5


def resolve_target(target: str) -> Callable[..., Path]:
    """Import ``"module:function"`` (e.g. ``simcore.pipeline:retrain``)."""
    module, _, name = target.partition(":")
    fn = getattr(importlib.import_module(module), name)
    if not callable(fn):
        raise TypeError(f"{target} is not callable")
    return fn


def gate_rejection(exc: BaseException) -> dict[str, Any] | None:
    """The gate result of a ``simcore.surrogate.gate.GateRejected``, else ``None``.

    simcore is imported only here, in the worker process, and only once a target failed.
    """
    try:
        from simcore.surrogate.gate import GateRejected
    except ImportError:  # pragma: no cover - simcore is installed with the service
        return None
    if not isinstance(exc, GateRejected):
        return None
    result: dict[str, Any] = exc.result.model_dump(mode="json")
    return result


def run_job(
    conn: Connection, target: str, database_url: str, job_id: str, kwargs: dict[str, Any]
) -> None:
    """Worker entry point: mark the job running, call ``target``, send the outcome.

    Sends exactly one of ``("ok", model_dir)``, ``("rejected", gate_result_json)`` (the target
    raised simcore's ``GateRejected``) or ``("error", message)`` through ``conn``; every
    failure, including one opening the database, ends as ``"error"``. The target has the
    signature of ``simcore.pipeline.retrain``.
    """
    engine = None
    last = 0.0

    def write(**values: Any) -> None:
        assert engine is not None
        with engine.begin() as db:
            db.execute(update(JobRow).where(JobRow.id == job_id).values(**values))

    def progress(fraction: float, message: str) -> None:
        nonlocal last
        now = time.monotonic()
        if now - last >= PROGRESS_INTERVAL_S or fraction >= 1.0:
            last = now
            write(progress=min(max(float(fraction), 0.0), 1.0), message=str(message)[:500])

    try:
        engine = make_engine(database_url)
        write(status="running", started_at=utcnow(), message="started")
        fn = resolve_target(target)
        paths = {k: Path(kwargs[k]) if kwargs.get(k) is not None else None
                 for k in ("models_dir", "active_model_dir")}
        out = fn(progress=progress, **{**kwargs, **paths})
        outcome = ("ok", str(out))
    except BaseException as exc:  # report every failure, including SystemExit
        try:
            gate = gate_rejection(exc)
        except Exception:  # a malformed result is reported as the original error
            gate = None
        if gate is not None:
            outcome = ("rejected", json.dumps(gate))
        else:
            tail = traceback.format_exception_only(type(exc), exc)[-1].strip()
            outcome = ("error", tail[:2000])
    try:
        conn.send(outcome)
    finally:
        conn.close()
        if engine is not None:
            engine.dispose()
