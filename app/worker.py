"""Code that runs inside the retrain worker process (spawned; imports simcore lazily).

The worker leads its own process group, so the campaign's pool workers and the
multiprocessing resource tracker it starts can be terminated with it as one tree
(:func:`app.jobs.kill_tree`). It dies with the service: on Linux the kernel sends it SIGTERM
when the service dies (``PR_SET_PDEATHSIG``), and a watchdog thread checks the parent pid as a
fallback; either way the whole group is killed. Every database write is fenced: it applies only
while the job is still ``running`` (not failed by a restart, not cancelled); a write that finds
the job in any other state kills the group at once.
"""

from __future__ import annotations

import ctypes
import importlib
import json
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from types import FrameType
from typing import Any

from sqlalchemy import Engine

from app.db import make_engine
from app.orm import utcnow
from app.repositories import retrain_jobs

#: Minimum time between two progress writes to the database, s.
PROGRESS_INTERVAL_S = 0.5
#: How often the watchdog thread checks that the service is still the parent, s.
WATCHDOG_INTERVAL_S = 0.5
#: ``prctl`` option: signal sent to this process when its parent dies (linux/prctl.h).
_PR_SET_PDEATHSIG = 1


def kill_own_group(reason: str) -> None:
    """SIGKILL this worker's process group (itself, its pool workers, the resource tracker);
    only this process when it does not lead a group of its own."""
    print(f"retrain worker {os.getpid()}: {reason}; stopping", file=sys.stderr, flush=True)
    if os.getpgrp() == os.getpid():
        os.killpg(os.getpid(), signal.SIGKILL)
    os.kill(os.getpid(), signal.SIGKILL)


def die_with_parent(parent_pid: int) -> None:
    """Lead a new process group and kill it when the service ``parent_pid`` is gone or asks
    (SIGTERM)."""
    os.setpgid(0, 0)

    def on_term(signum: int, frame: FrameType | None) -> None:
        kill_own_group(f"signal {signal.Signals(signum).name}")

    signal.signal(signal.SIGTERM, on_term)
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != parent_pid:  # the service died before the death signal was armed
        kill_own_group(f"service {parent_pid} is gone")

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(WATCHDOG_INTERVAL_S)
        kill_own_group(f"service {parent_pid} is gone")

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def resolve_target(target: str) -> Callable[..., Path]:
    """Import ``"module:function"`` (e.g. ``simcore.retrain:retrain``)."""
    module, _, name = target.partition(":")
    fn = getattr(importlib.import_module(module), name)
    if not callable(fn):
        raise TypeError(f"{target} is not callable")
    return fn


def gate_rejection(exc: BaseException) -> dict[str, Any] | None:
    """The gate result of a ``simcore.surrogate.gate.GateRejected``, else ``None``.

    simcore is never imported here: a target that did not import the gate cannot have raised
    its exception (and importing it would take seconds after a failure).
    """
    gate = sys.modules.get("simcore.surrogate.gate")
    if gate is None or not isinstance(exc, gate.GateRejected):
        return None
    result: dict[str, Any] = exc.result.model_dump(mode="json")
    return result


def fenced_write(engine: Engine, job_id: str, expected: str, **values: Any) -> None:
    """Update the job only while its status is ``expected``; otherwise the job is no longer
    this worker's (failed by a restart, cancelled): kill the worker's group."""
    with engine.begin() as db:
        changed = retrain_jobs.update_if_status(db, job_id, expected, values)
    if changed == 0:
        kill_own_group(f"job {job_id} is no longer {expected}")


def run_job(
    conn: Connection,
    target: str,
    database_url: str,
    job_id: str,
    kwargs: dict[str, Any],
    parent_pid: int,
) -> None:
    """Worker entry point: mark the job running, call ``target``, send the outcome.

    Sends exactly one of ``("ok", model_dir)``, ``("rejected", gate_result_json)`` (the target
    raised simcore's ``GateRejected``) or ``("error", message)`` through ``conn``; every
    exception, including one opening the database, ends as ``"error"``. A worker that dies
    sends nothing; the runner reports its exit code. The target has the signature of
    ``simcore.retrain.retrain``.
    """
    die_with_parent(parent_pid)
    engine = None
    last = 0.0

    def progress(fraction: float, message: str) -> None:
        nonlocal last
        now = time.monotonic()
        if now - last >= PROGRESS_INTERVAL_S or fraction >= 1.0:
            last = now
            assert engine is not None
            fenced_write(engine, job_id, "running",
                         progress=min(max(float(fraction), 0.0), 1.0), message=str(message)[:500])

    try:
        engine = make_engine(database_url)
        fenced_write(engine, job_id, "queued",
                     status="running", started_at=utcnow(), message="started")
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
