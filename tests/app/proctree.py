"""Process trees read from /proc (psutil is not installed): the retrain worker and its group."""

from __future__ import annotations

import time
from pathlib import Path


def _stat(pid: int) -> tuple[str, int, int] | None:
    """``(state, ppid, pgrp)`` of a process, ``None`` if it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return fields[0], int(fields[1]), int(fields[2])


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def _live() -> dict[int, tuple[str, int, int]]:
    """Every process that is not a zombie: pid -> (state, ppid, pgrp)."""
    out = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (stat := _stat(int(entry.name))) and stat[0] != "Z":
            out[int(entry.name)] = stat
    return out


def descendants(pid: int) -> set[int]:
    """Live (non-zombie) descendants of ``pid``."""
    procs = _live()
    found: set[int] = set()
    frontier = {pid}
    while frontier:
        frontier = {p for p, (_, ppid, _) in procs.items() if ppid in frontier} - found
        found |= frontier
    return found


def alive(pids: set[int]) -> set[int]:
    """Those of ``pids`` that still run (not zombies)."""
    return {p for p in pids if (stat := _stat(p)) is not None and stat[0] != "Z"}


def worker_of(pid: int, timeout_s: float = 30.0) -> int:
    """Pid of the retrain worker of the service ``pid``: its child started by multiprocessing's
    spawn (the resource tracker is not one)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        workers = [p for p, (_, ppid, _) in _live().items()
                   if ppid == pid and b"spawn_main" in _cmdline(p)]
        if workers:
            return workers[0]
        time.sleep(0.05)
    raise AssertionError(f"no retrain worker under process {pid} after {timeout_s} s")


def job_tree(worker: int, children: int, timeout_s: float = 60.0) -> set[int]:
    """The worker and its descendants, once it has at least ``children`` of them."""
    deadline = time.monotonic() + timeout_s
    while len(below := descendants(worker)) < children:
        assert time.monotonic() < deadline, f"worker {worker} has only {sorted(below)} below"
        time.sleep(0.05)
    return {worker} | below


def wait_gone(pids: set[int], timeout_s: float) -> set[int]:
    """Wait until none of ``pids`` runs; returns those still running at the deadline."""
    deadline = time.monotonic() + timeout_s
    while (left := alive(pids)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return left
