"""Retrain job runner: one spawned worker process per job, results via a pipe."""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
from collections.abc import Callable
from multiprocessing.process import BaseProcess
from typing import Any

from app.worker import run_job

log = logging.getLogger(__name__)

#: Called in a thread when a job's worker ended: (job_id, outcome, payload); outcome is
#: ``"ok"`` (payload: the model directory), ``"rejected"`` (payload: the gate result as JSON)
#: or ``"error"`` (payload: the error message).
FinishCallback = Callable[[str, str, str], None]


class JobRunner:
    """Start retrain workers without blocking the event loop.

    Parameters
    ----------
    target
        ``"module:function"`` with the signature of ``simcore.pipeline.retrain``.
    database_url
        Where the worker writes progress.
    max_workers
        Jobs running at once; further jobs wait in state ``queued``.
    """

    def __init__(self, target: str, database_url: str, max_workers: int = 1) -> None:
        self.target = target
        self._url = database_url
        self._slots = asyncio.Semaphore(max_workers)
        self._procs: dict[str, BaseProcess] = {}
        self._pending: set[str] = set()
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
                if self._stopping:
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

    def _execute(self, job_id: str, kwargs: dict[str, Any]) -> tuple[str, str]:
        ctx = multiprocessing.get_context("spawn")
        receiver, sender = ctx.Pipe(duplex=False)
        proc = ctx.Process(
            target=run_job,
            args=(sender, self.target, self._url, job_id, kwargs),
            name=f"retrain-{job_id}",
        )
        proc.start()
        sender.close()
        self._procs[job_id] = proc
        try:
            outcome, payload = receiver.recv()
        except EOFError:
            proc.join()
            outcome, payload = "error", f"worker process exited with code {proc.exitcode}"
        finally:
            receiver.close()
            proc.join()
            self._procs.pop(job_id, None)
        return outcome, payload

    def shutdown(self) -> list[str]:
        """Terminate running workers; returns the ids of the jobs that were cut short
        (running or still waiting for a slot)."""
        self._stopping = True
        cut = sorted(self._pending | set(self._procs))
        for proc in list(self._procs.values()):
            proc.terminate()
        for proc in list(self._procs.values()):
            proc.join(timeout=5)
        return cut
