"""Retrain job runner: one spawned worker process per job, results via a pipe.

Each worker leads its own process group (:mod:`app.worker`); cancelling a job, the end of a
job and the service's shutdown kill that whole group, so no campaign pool worker or resource
tracker outlives its job.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable
from multiprocessing.connection import wait
from multiprocessing.process import BaseProcess
from typing import Any

from app.worker import run_job

log = logging.getLogger(__name__)

#: Called in a thread when a job's worker ended: (job_id, outcome, payload); outcome is
#: ``"ok"`` (payload: the model directory), ``"rejected"`` (payload: the gate result as JSON)
#: or ``"error"`` (payload: the error message).
FinishCallback = Callable[[str, str, str], None]
#: How long a worker may take to exit after it sent its outcome, s; then its tree is killed
#: (a pool still running a task would keep it alive).
EXIT_GRACE_S = 5.0


def exit_text(exitcode: int | None) -> str:
    """Why a worker ended without an outcome, from its exit code."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = str(-exitcode)
        return f"worker process killed by signal {name}"
    return f"worker process exited with code {exitcode} without reporting an outcome"


def kill_tree(proc: BaseProcess) -> None:
    """SIGKILL a worker's process group (the worker, its pool workers, the resource tracker),
    or the worker alone if it has not made its group yet. Call before the worker is joined,
    so that its pid cannot have been reused."""
    if proc.pid is None:
        return
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):  # no group led by the worker (yet)
        pass
    if proc.exitcode is None:
        proc.kill()


class JobRunner:
    """Start retrain workers without blocking the event loop.

    Parameters
    ----------
    target
        ``"module:function"`` with the signature of ``simcore.retrain.retrain``.
    database_url
        Where the worker writes progress.
    max_workers
        Jobs running at once; further jobs wait in state ``queued``.
    """

    def __init__(self, target: str, database_url: str, max_workers: int = 1) -> None:
        self.target = target
        self._url = database_url
        self._slots = asyncio.Semaphore(max_workers)
        self._lock = threading.Lock()
        self._procs: dict[str, BaseProcess] = {}
        self._pending: set[str] = set()
        self._cancelled: set[str] = set()
        self._tasks: set[asyncio.Task[None]] = set()
        self._stopping = False
        self._loop: asyncio.AbstractEventLoop | None = None

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        """Event loop that owns the background tasks (set by the lifespan)."""
        self._loop = loop

    def launch(self, job_id: str, kwargs: dict[str, Any], finish: FinishCallback) -> None:
        """Run the job in the background (callable from any thread); ``finish`` records it."""
        assert self._loop is not None, "JobRunner.bind() was not called"
        self._pending.add(job_id)
        self._loop.call_soon_threadsafe(self._spawn_task, job_id, kwargs, finish)

    def _spawn_task(self, job_id: str, kwargs: dict[str, Any], finish: FinishCallback) -> None:
        task = asyncio.create_task(self._run(job_id, kwargs, finish), name=f"job-{job_id}")
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _run(self, job_id: str, kwargs: dict[str, Any], finish: FinishCallback) -> None:
        try:
            async with self._slots:
                if self._stopping or job_id in self._cancelled:
                    return
                try:
                    outcome, payload = await asyncio.to_thread(self._execute, job_id, kwargs)
                except Exception as exc:  # e.g. the worker process could not be started
                    log.exception("running job %s failed", job_id)
                    outcome, payload = "error", f"worker could not run: {exc!r}"[:2000]
            if self._stopping:
                return
            try:
                await asyncio.to_thread(finish, job_id, outcome, payload)
            except Exception:
                log.exception("recording the outcome of job %s failed", job_id)
        finally:
            self._pending.discard(job_id)
            self._cancelled.discard(job_id)

    def _execute(self, job_id: str, kwargs: dict[str, Any]) -> tuple[str, str]:
        ctx = multiprocessing.get_context("spawn")
        receiver, sender = ctx.Pipe(duplex=False)
        proc = ctx.Process(
            target=run_job,
            args=(sender, self.target, self._url, job_id, kwargs, os.getpid()),
            name=f"retrain-{job_id}",
        )
        # Started from this thread, which waits for the worker to end: the kernel's parent-death
        # signal (app.worker) fires when the thread that started the process exits.
        with self._lock:  # a cancel or shutdown sees either no process or a started one
            if self._stopping or job_id in self._cancelled:
                return "error", "cancelled before its worker started"
            proc.start()
            self._procs[job_id] = proc
        sender.close()
        outcome: tuple[str, str] | None = None
        try:
            # The process's sentinel, not only the pipe: pool workers forked by a worker that
            # died hold the pipe's write end open.
            if receiver in wait([receiver, proc.sentinel]):
                try:
                    outcome = receiver.recv()
                except EOFError:
                    pass
            wait([proc.sentinel], timeout=EXIT_GRACE_S)
        finally:
            receiver.close()
            with self._lock:
                kill_tree(proc)
                proc.join()
                self._procs.pop(job_id, None)
        return outcome or ("error", exit_text(proc.exitcode))

    def cancel(self, job_id: str) -> None:
        """Stop a job: it never starts if still waiting, its worker tree is killed if running."""
        with self._lock:
            if job_id in self._pending:
                self._cancelled.add(job_id)
            proc = self._procs.get(job_id)
            if proc is not None:
                kill_tree(proc)

    def shutdown(self) -> list[str]:
        """Kill every running worker's process tree; returns the ids of the jobs that were cut
        short (running or still waiting for a slot)."""
        with self._lock:
            self._stopping = True
            cut = sorted(self._pending | set(self._procs))
            for proc in self._procs.values():
                kill_tree(proc)
        return cut
