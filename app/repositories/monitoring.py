"""Monitoring rows: drift alerts, state adoptions, drift tests and the learnt state
(``alerts``, ``state_adoptions``, ``drift_tests``, ``state_posteriors`` tables).

:class:`app.monitoring.monitor.Monitor` calls the ``Connection`` functions inside the passage
writer's transaction (and its own checkpoints); the services the ``Session`` ones.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from datetime import datetime
from typing import Any, Literal

from sqlalchemy import Connection, Row, bindparam, func, insert, select, update
from sqlalchemy.dialects.postgresql import insert as postgresql_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.orm import Session

from app.orm import AlertRow, DriftTestRow, StateAdoptionRow, StatePosteriorRow, passages_table

_UPDATE_DRIFT_TEST = update(DriftTestRow).where(
    DriftTestRow.bridge_id == bindparam("b_bridge"), DriftTestRow.output == bindparam("b_output"))


def open_alert_count(session: Session, bridge_id: str) -> int:
    """How many alerts of a bridge are not acknowledged."""
    return session.scalar(select(func.count()).select_from(AlertRow).where(
        AlertRow.bridge_id == bridge_id, AlertRow.acknowledged_at.is_(None))) or 0


def adoptions(session: Session, bridge_id: str) -> list[StateAdoptionRow]:
    """Every state adoption of a bridge, newest first."""
    return list(session.scalars(select(StateAdoptionRow).where(
        StateAdoptionRow.bridge_id == bridge_id).order_by(StateAdoptionRow.adopted_at.desc())))


def add_adoption(session: Session, row: StateAdoptionRow) -> None:
    """Insert ``row`` (flushed, not committed)."""
    session.add(row)
    session.flush()


def alerts(session: Session, bridge_id: str,
           status: Literal["open", "acknowledged"] | None) -> list[AlertRow]:
    """Alerts of a bridge, newest first, optionally only open or acknowledged ones."""
    stmt = select(AlertRow).where(AlertRow.bridge_id == bridge_id)
    if status == "open":
        stmt = stmt.where(AlertRow.acknowledged_at.is_(None))
    elif status == "acknowledged":
        stmt = stmt.where(AlertRow.acknowledged_at.is_not(None))
    return list(session.scalars(stmt.order_by(AlertRow.raised_at.desc())))


def get_alert(session: Session, alert_id: str) -> AlertRow | None:
    """The alert ``alert_id``, ``None`` if unknown."""
    return session.get(AlertRow, alert_id)


# --- inside a connection's transaction (the monitor) ------------------------------------

def add_drift_tests(conn: Connection, keys: Iterable[tuple[str, str]], now: datetime) -> None:
    """Insert zero drift tests of ``(bridge, output)`` keys; a row another process inserted
    first is kept (``ON CONFLICT DO NOTHING``)."""
    dialect_insert = postgresql_insert if conn.dialect.name == "postgresql" else sqlite_insert
    conn.execute(dialect_insert(DriftTestRow).on_conflict_do_nothing().values([
        {"bridge_id": b, "output": o, "upper": 0.0, "lower": 0.0, "n_passages": 0,
         "last_z": None, "updated_at": now} for b, o in keys]))


def lock_drift_tests(conn: Connection, bridges: Sequence[str]) -> list[Row[Any]]:
    """The drift-test rows of ``bridges``, locked (``FOR UPDATE``) in (bridge, output) order,
    the one order of every process, so two writers cannot deadlock."""
    return list(conn.execute(
        select(DriftTestRow).where(DriftTestRow.bridge_id.in_(bridges))
        .order_by(DriftTestRow.bridge_id, DriftTestRow.output).with_for_update()))


def store_drift_tests(conn: Connection, rows: Sequence[Mapping[str, Any]]) -> None:
    """Update drift tests: each mapping has ``b_bridge``, ``b_output`` and the new
    ``upper``, ``lower``, ``n_passages``, ``last_z``, ``updated_at``."""
    conn.execute(_UPDATE_DRIFT_TEST, list(rows))


def drift_tests(conn: Connection, bridge_id: str) -> list[Row[Any]]:
    """The bridge's drift-test rows by output."""
    return list(conn.execute(select(DriftTestRow).where(DriftTestRow.bridge_id == bridge_id)
                             .order_by(DriftTestRow.output)))


def open_alert_ids(conn: Connection, bridges: Sequence[str]) -> dict[tuple[str, str, str], str]:
    """``{(bridge, output, direction): alert id}`` of the unacknowledged alerts of
    ``bridges``."""
    return {(a.bridge_id, a.output, a.direction): a.id for a in conn.execute(
        select(AlertRow.id, AlertRow.bridge_id, AlertRow.output, AlertRow.direction).where(
            AlertRow.bridge_id.in_(bridges), AlertRow.acknowledged_at.is_(None)))}


def raise_alert(conn: Connection, values: Mapping[str, Any]) -> None:
    """Insert an alert row of ``values`` (every column)."""
    conn.execute(insert(AlertRow).values(**values))


def repeat_alert(conn: Connection, alert_id: str, passage_id: str, now: datetime) -> None:
    """Count one more crossing of an open alert, by passage ``passage_id``."""
    conn.execute(update(AlertRow).where(AlertRow.id == alert_id).values(
        n_crossings=AlertRow.n_crossings + 1, last_passage_id=passage_id, last_crossed_at=now))


def last_passage_seq(conn: Connection, bridge_id: str) -> int:
    """The storage position of the bridge's newest passage (0 without one)."""
    return int(conn.execute(select(func.coalesce(func.max(passages_table.c.seq), 0)).where(
        passages_table.c.bridge_id == bridge_id)).scalar_one())


def monitored_passage_rows(conn: Connection, bridge_id: str, model_version: str,
                           after_seq: int, stored_since: datetime | None) -> list[Row[Any]]:
    """The bridge's stored monitored passages under ``model_version`` after storage position
    ``after_seq`` (and stored at or after ``stored_since``), in storage order."""
    p = passages_table.c
    where = [p.seq > after_seq]
    if stored_since is not None:
        where.insert(0, p.created_at >= stored_since)
    return list(conn.execute(
        select(passages_table)
        .where(p.bridge_id == bridge_id, p.monitored, p.model_version == model_version, *where)
        .order_by(p.seq)))


def learnt_states(conn: Connection) -> dict[str, Row[Any]]:
    """Every bridge's stored learnt state (``state_posteriors`` row) by bridge."""
    return {r.bridge_id: r for r in conn.execute(select(StatePosteriorRow))}


def write_learnt_state(conn: Connection, bridge_id: str, values: Mapping[str, Any]) -> None:
    """Store the bridge's learnt state ``values`` (every column but the bridge), replacing
    the row it had."""
    done = conn.execute(update(StatePosteriorRow).where(
        StatePosteriorRow.bridge_id == bridge_id).values(**values))
    if done.rowcount == 0:
        conn.execute(insert(StatePosteriorRow).values(bridge_id=bridge_id, **values))
