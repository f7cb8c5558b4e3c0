"""Retrain job rows (``jobs`` table).

Every change of a job's state is fenced by its current state (an ``UPDATE ... WHERE
status = ...``): each writer answers how many rows it changed.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import Connection, desc, func, select, update
from sqlalchemy.orm import Session

from app.orm import JOB_ACTIVE_STATES, JobRow

#: States of a job that ended without success.
ENDED_WITHOUT_SUCCESS = ("failed", "rejected", "cancelled")


def get(session: Session, job_id: str) -> JobRow | None:
    """The job ``job_id``, ``None`` if unknown."""
    return session.get(JobRow, job_id)


def add(session: Session, row: JobRow) -> None:
    """Insert ``row`` (not flushed nor committed: the commit raises ``IntegrityError`` when
    the bridge has an active job already)."""
    session.add(row)


def versions(session: Session, bridge_id: str) -> set[str]:
    """The version names of every job of a bridge."""
    return set(session.scalars(select(JobRow.version).where(JobRow.bridge_id == bridge_id)))


def active_id(session: Session, bridge_id: str) -> str | None:
    """The id of the bridge's queued or running job, ``None`` if it has none."""
    return session.scalar(select(JobRow.id).where(
        JobRow.bridge_id == bridge_id, JobRow.status.in_(JOB_ACTIVE_STATES)))


def ended_without_success(session: Session) -> list[JobRow]:
    """Every job that ended failed, rejected or cancelled."""
    return list(session.scalars(select(JobRow).where(JobRow.status.in_(ENDED_WITHOUT_SUCCESS))))


def newest(session: Session, bridge_id: str | None, status: str | None,
           limit: int) -> list[JobRow]:
    """At most ``limit`` jobs, newest first, optionally of one bridge and in one state."""
    stmt = select(JobRow).order_by(desc(JobRow.created_at), desc(JobRow.id)).limit(limit)
    if bridge_id is not None:
        stmt = stmt.where(JobRow.bridge_id == bridge_id)
    if status is not None:
        stmt = stmt.where(JobRow.status == status)
    return list(session.scalars(stmt))


def count_by_state(db: Session | Connection) -> dict[str, int]:
    """How many jobs are in each state (states without a job left out)."""
    rows = db.execute(select(JobRow.status, func.count()).group_by(JobRow.status))
    return {status: count for status, count in rows}


def end_if_active(session: Session, job_id: str, values: dict[str, Any]) -> int:
    """Set ``values`` on the job if it is still queued or running; rows changed (0 or 1)."""
    return int(session.execute(
        update(JobRow).where(JobRow.id == job_id, JobRow.status.in_(JOB_ACTIVE_STATES))
        .values(**values)
    ).rowcount)  # type: ignore[attr-defined]


def update_if_status(db: Session | Connection, job_id: str, expected: str,
                     values: dict[str, Any]) -> int:
    """Set ``values`` on the job if its status is ``expected``; rows changed (0 or 1)."""
    return int(db.execute(
        update(JobRow).where(JobRow.id == job_id, JobRow.status == expected).values(**values)
    ).rowcount)  # type: ignore[attr-defined]


def cancel_if_active(session: Session, job_id: str, unless_message: str,
                     finished_at: datetime) -> int:
    """End the job ``cancelled`` if it is queued or running and its message is not
    ``unless_message``; rows changed (0 or 1)."""
    return int(session.execute(
        update(JobRow)
        .where(JobRow.id == job_id, JobRow.status.in_(JOB_ACTIVE_STATES),
               JobRow.message != unless_message)
        .values(status="cancelled", message="cancelled", finished_at=finished_at)
    ).rowcount)  # type: ignore[attr-defined]


def fail_active(session: Session, reason: str, job_ids: Sequence[str] | None,
                finished_at: datetime) -> int:
    """End queued and running jobs (all, or those of ``job_ids``) ``failed`` with ``reason``;
    rows changed."""
    stmt = update(JobRow).where(JobRow.status.in_(JOB_ACTIVE_STATES))
    if job_ids is not None:
        stmt = stmt.where(JobRow.id.in_(job_ids))
    result = session.execute(
        stmt.values(status="failed", error=reason, message="failed", finished_at=finished_at)
    )
    return int(result.rowcount)  # type: ignore[attr-defined]
