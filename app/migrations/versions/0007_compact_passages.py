"""compact passages: typed columns, shared contexts and a packed detail instead of a JSON answer

- ``passage_contexts``: the parts of answers shared by many passages (model id, input names,
  each response's name, unit, skill, surrogate error, limit and basis), content-addressed.
- ``passages``: rebuilt with typed columns (inputs; per output the expected and characteristic
  value, utilisation and measured value; governing criterion, max utilisation, flags, model
  version), the rest of the answer packed in ``detail`` (app.passage_codec), times as integer
  microseconds on SQLite, ``seq`` 64-bit on PostgreSQL and AUTOINCREMENT on SQLite (a seq is
  never handed out twice, even after the archive deleted the newest passages), and an index
  for every listing filter. Every stored answer is converted and checked to decode byte for
  byte; an answer of an older layout is kept verbatim in its detail.
- ``state_posteriors.last_seq``: 64-bit on PostgreSQL, like ``passages.seq``.

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-17

"""

from collections.abc import Sequence
from typing import Any

import sqlalchemy as sa
from alembic import op

from app.passage_codec import CodecError, decode, encode, encode_verbatim
from app.passage_store import insert_contexts

# revision identifiers, used by Alembic.
revision: str = "0007"
down_revision: str | Sequence[str] | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_FEATURES = ("elastic_modulus_pa", "damping_ratio", "carbody_mass_kg", "speed_kmh")
_OUTPUTS = (
    "max_midspan_displacement_m",
    "max_deck_acceleration_m_s2",
    "max_wheel_unloading_rate",
    "max_derailment_coefficient",
    "max_carbody_vertical_acceleration_m_s2",
    "max_carbody_lateral_acceleration_m_s2",
)
_KINDS = ("value", "characteristic", "utilisation", "measured")
_INDEXES = (
    ("ux_passages_id", ["id"], True),
    ("ux_passages_client_id", ["bridge_id", "client_passage_id"], True),
    ("ix_passages_bridge_seq", ["bridge_id", "seq"], False),
    ("ix_passages_passed", ["passed_at", "seq"], False),
    ("ix_passages_bridge_passed", ["bridge_id", "passed_at", "seq"], False),
    ("ix_passages_verdict_passed", ["verdict", "passed_at", "seq"], False),
    ("ix_passages_bridge_verdict_passed", ["bridge_id", "verdict", "passed_at", "seq"], False),
    ("ix_passages_governing_passed", ["governing_criterion", "passed_at", "seq"], False),
    ("ix_passages_bridge_governing_passed",
     ["bridge_id", "governing_criterion", "passed_at", "seq"], False),
)
_CHUNK = 2000


def _time(sqlite: bool) -> sa.types.TypeEngine[Any]:
    return sa.BigInteger() if sqlite else sa.DateTime(timezone=True)


def _new_passages(name: str, sqlite: bool) -> list[Any]:
    return [
        name,
        sa.Column("seq", sa.BigInteger().with_variant(sa.Integer(), "sqlite"), primary_key=True,
                  autoincrement=True),
        sa.Column("id", sa.String(32), nullable=False),
        sa.Column("bridge_id", sa.String(64), nullable=False),
        sa.Column("passed_at", _time(sqlite), nullable=False),
        sa.Column("created_at", _time(sqlite), nullable=False),
        sa.Column("verdict", sa.String(16), nullable=False),
        sa.Column("governing_criterion", sa.SmallInteger(), nullable=True),
        sa.Column("max_utilisation", sa.Float(), nullable=True),
        sa.Column("in_domain", sa.Boolean(), nullable=False),
        sa.Column("monitored", sa.Boolean(), nullable=False),
        sa.Column("model_version", sa.String(64), nullable=False),
        sa.Column("client_passage_id", sa.String(128), nullable=True),
        sa.Column("request_sha256", sa.LargeBinary(32), nullable=True),
        sa.Column("context_id", sa.BigInteger(), sa.ForeignKey("passage_contexts.id"),
                  nullable=False),
        *[sa.Column(f, sa.Float(), nullable=True) for f in _FEATURES],
        *[sa.Column(f"{o}_{k}", sa.Float(), nullable=True) for o in _OUTPUTS for k in _KINDS],
        sa.Column("detail", sa.LargeBinary(), nullable=False),
    ]


def _as_utc(value: Any) -> Any:
    from datetime import UTC

    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def _micros(value: Any) -> int:
    from datetime import UTC, datetime, timedelta

    return (value - datetime(1970, 1, 1, tzinfo=UTC)) // timedelta(microseconds=1)


def upgrade() -> None:
    """Upgrade schema (passages rebuilt and every row converted)."""
    conn = op.get_bind()
    sqlite = conn.dialect.name == "sqlite"
    op.create_table("passage_contexts",
                    sa.Column("id", sa.BigInteger(), primary_key=True, autoincrement=False),
                    sa.Column("body", sa.JSON(), nullable=False))
    new = op.create_table(*_new_passages("passages_v7", sqlite), sqlite_autoincrement=True)
    old = sa.table("passages", sa.column("seq", sa.Integer()), sa.column("answer", sa.JSON()),
                   sa.column("passed_at", sa.DateTime(timezone=True)),
                   sa.column("created_at", sa.DateTime(timezone=True)),
                   sa.column("request_sha256", sa.String()))
    last = 0
    while True:
        rows = conn.execute(sa.select(old).where(old.c.seq > last).order_by(old.c.seq)
                            .limit(_CHUNK)).all()
        if not rows:
            break
        out, bodies = [], {}
        for r in rows:
            passed_at, created_at = _as_utc(r.passed_at), _as_utc(r.created_at)
            try:
                row, cid, body = encode(r.answer, passed_at, created_at, r.request_sha256 or None)
            except (CodecError, KeyError, TypeError, ValueError):
                row, cid, body = encode_verbatim(r.answer, passed_at, created_at,
                                                 r.request_sha256 or None)
            if sqlite:
                row["passed_at"], row["created_at"] = _micros(passed_at), _micros(created_at)
            out.append({**row, "seq": r.seq})
            bodies[cid] = body
        insert_contexts(conn, bodies)
        conn.execute(sa.insert(new), out)
        last = rows[-1].seq
    op.drop_table("passages")
    op.rename_table("passages_v7", "passages")
    for name, columns, unique in _INDEXES:
        if sqlite and columns[-1] == "seq":  # every SQLite index ends with the rowid (seq)
            columns = columns[:-1]
        op.create_index(name, "passages", columns, unique=unique)
    if not sqlite:
        conn.execute(sa.text("SELECT setval(pg_get_serial_sequence('passages', 'seq'), "
                             "COALESCE(MAX(seq), 0) + 1, false) FROM passages"))
        op.alter_column("state_posteriors", "last_seq", type_=sa.BigInteger())


def downgrade() -> None:
    """Downgrade schema (the JSON answers rebuilt from the typed columns)."""
    from datetime import UTC, datetime, timedelta

    conn = op.get_bind()
    sqlite = conn.dialect.name == "sqlite"
    old = op.create_table(
        "passages_v6",
        sa.Column("seq", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("id", sa.String(length=32), nullable=False),
        sa.Column("bridge_id", sa.String(length=64), nullable=False),
        sa.Column("passed_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("verdict", sa.String(length=16), nullable=False),
        sa.Column("client_passage_id", sa.String(length=128), nullable=True),
        sa.Column("request_sha256", sa.String(length=64), nullable=False),
        sa.Column("answer", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("seq"),
        sa.UniqueConstraint("id"),
    )
    new = sa.Table("passages", sa.MetaData(), *_new_passages("passages", sqlite)[1:])
    contexts = sa.table("passage_contexts", sa.column("id"), sa.column("body", sa.JSON()))
    bodies = {cid: body for cid, body in conn.execute(sa.select(contexts))}
    epoch = datetime(1970, 1, 1, tzinfo=UTC)
    last = 0
    while True:
        rows = conn.execute(sa.select(new).where(new.c.seq > last).order_by(new.c.seq)
                            .limit(_CHUNK)).all()
        if not rows:
            break
        out = []
        for r in rows:
            m = dict(r._mapping)
            if sqlite:
                m["passed_at"] = epoch + timedelta(microseconds=m["passed_at"])
                m["created_at"] = epoch + timedelta(microseconds=m["created_at"])
            out.append({"seq": m["seq"], "id": m["id"], "bridge_id": m["bridge_id"],
                        "passed_at": m["passed_at"], "verdict": m["verdict"],
                        "client_passage_id": m["client_passage_id"],
                        "request_sha256": (m["request_sha256"] or b"").hex(),
                        "answer": decode(m, bodies[m["context_id"]]),
                        "created_at": m["created_at"]})
        conn.execute(sa.insert(old), out)
        last = rows[-1].seq
    op.drop_table("passages")
    op.drop_table("passage_contexts")
    op.rename_table("passages_v6", "passages")
    op.create_index("ix_passages_bridge_passed", "passages", ["bridge_id", "passed_at"])
    op.create_index("ux_passages_client_id", "passages", ["bridge_id", "client_passage_id"],
                    unique=True)
    if not sqlite:
        conn.execute(sa.text("SELECT setval(pg_get_serial_sequence('passages', 'seq'), "
                             "COALESCE(MAX(seq), 0) + 1, false) FROM passages"))
        op.alter_column("state_posteriors", "last_seq", type_=sa.Integer())
