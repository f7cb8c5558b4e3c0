"""SQLAlchemy tables: bridges, models, passages, jobs, and the monitoring tables (drift tests,
alerts, learnt state and its adoptions), API keys and the service revision; the schema is owned
by Alembic."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    Column,
    DateTime,
    Dialect,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    SmallInteger,
    String,
    Table,
    Text,
    TypeDecorator,
    text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column
from sqlalchemy.types import TypeEngine

from app.vocab import FEATURE_NAMES, OUTPUT_NAMES, VERDICTS

#: Passage input columns, one per surrogate feature the service fills (SI units).
KNOWN_FEATURE_COLUMNS = FEATURE_NAMES

#: Job states; ``queued`` and ``running`` are "active" (one per bridge at a time); ``succeeded``,
#: ``rejected``, ``failed`` and ``cancelled`` are terminal (``app.vocab.JobStatus``).
JOB_ACTIVE_STATES = ("queued", "running")


def utcnow() -> datetime:
    """Current time, timezone-aware UTC."""
    return datetime.now(UTC)


class Base(DeclarativeBase):
    """Declarative base of every table."""


class BridgeRow(Base):
    """A monitored bridge with its current inspection values and code limits."""

    __tablename__ = "bridges"

    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    #: Length between the end supports, m: the span of a simply supported girder, the sum of
    #: the spans of a continuous one (NOT NULL since 0001; SQLite cannot relax that without
    #: recreating ``bridges``, which fails while other tables reference it).
    span_m: Mapped[float] = mapped_column(Float)
    #: Span lengths left to right (m) of a continuous girder of 2 or 3 spans; null for a
    #: simply supported girder of ``span_m`` (migration 0010).
    spans_m: Mapped[list[float] | None] = mapped_column(JSON(none_as_null=True), nullable=True)
    elastic_modulus_pa: Mapped[float] = mapped_column(Float)
    damping_ratio: Mapped[float] = mapped_column(Float)
    #: Standard deviations of the inspected E (Pa) and damping ratio (1), the same for every
    #: passage (migration 0004).
    elastic_modulus_std_pa: Mapped[float] = mapped_column(Float)
    damping_ratio_std: Mapped[float] = mapped_column(Float)
    #: Cross-section and mass properties (simcore ``BridgeConfig``; migration 0002).
    poisson_ratio: Mapped[float] = mapped_column(Float)
    area_m2: Mapped[float] = mapped_column(Float)
    inertia_vertical_m4: Mapped[float] = mapped_column(Float)
    inertia_lateral_m4: Mapped[float] = mapped_column(Float)
    torsion_constant_m4: Mapped[float] = mapped_column(Float)
    density_kg_m3: Mapped[float] = mapped_column(Float)
    extra_mass_kg_m: Mapped[float] = mapped_column(Float)
    track_eccentricity_m: Mapped[float] = mapped_column(Float)
    deck_width_m: Mapped[float] = mapped_column(Float)
    rail_height_above_shear_centre_m: Mapped[float] = mapped_column(Float)
    limits: Mapped[dict[str, Any]] = mapped_column(JSON)
    #: Per output ``{"absolute": ..., "relative": ...}`` standard deviations of a measurement
    #: (output units and 1; migration 0005).
    sensor_noise: Mapped[dict[str, dict[str, float]]] = mapped_column(JSON)
    #: Recorded basis texts by limit name (admin texts, "set by admin on ..."); a limit
    #: missing here has its code value's basis (app.limits).
    limit_basis: Mapped[dict[str, str]] = mapped_column(JSON, default=dict)
    active_model_version: Mapped[str | None] = mapped_column(String(64), nullable=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class ModelRow(Base):
    """A registered surrogate version of one bridge (card copied from card.json)."""

    __tablename__ = "models"

    bridge_id: Mapped[str] = mapped_column(ForeignKey("bridges.id"), primary_key=True)
    version: Mapped[str] = mapped_column(String(64), primary_key=True)
    path: Mapped[str] = mapped_column(Text)
    sha256: Mapped[str] = mapped_column(String(64))
    card: Mapped[dict[str, Any]] = mapped_column(JSON)
    registered_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class UtcTimestamp(TypeDecorator[datetime]):
    """A timezone-aware UTC datetime: ``timestamptz`` on PostgreSQL; on SQLite an integer of
    microseconds since 1970-01-01T00:00:00Z (8 bytes instead of a 26-character text, exact,
    ordered like the times)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def load_dialect_impl(self, dialect: Dialect) -> TypeEngine[Any]:
        if dialect.name == "sqlite":
            return dialect.type_descriptor(BigInteger())
        return dialect.type_descriptor(DateTime(timezone=True))

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> Any:
        """A naive datetime is taken as UTC, as SQLite's other timestamp columns give them."""
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        if value is None or dialect.name != "sqlite":
            return value
        return (value - EPOCH) // MICROSECOND

    def process_result_value(self, value: Any, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if dialect.name == "sqlite":
            return EPOCH + value * MICROSECOND
        return value.astimezone(UTC)


#: Origin and unit of :class:`UtcTimestamp` on SQLite.
EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
MICROSECOND = timedelta(microseconds=1)

#: Per output, the typed columns of a stored passage (``<output>_<kind>``): expected and
#: characteristic value (output unit), utilisation (1) and the measured value (output unit).
RESPONSE_COLUMN_KINDS = ("value", "characteristic", "utilisation", "measured")


def response_column(output: str, kind: str) -> str:
    """Name of the passage column holding ``kind`` of ``output``."""
    return f"{output}_{kind}"


passages_table = Table(
    "passages",
    Base.metadata,
    Column("seq", BigInteger().with_variant(Integer(), "sqlite"), primary_key=True,
           autoincrement=True),
    Column("id", String(32), nullable=False),
    Column("bridge_id", String(64), nullable=False),
    Column("passed_at", UtcTimestamp(), nullable=False),
    Column("created_at", UtcTimestamp(), nullable=False),
    Column("verdict", String(16), nullable=False),
    #: Position of the governing output in app.vocab.OUTPUT_NAMES (app.passage_codec).
    Column("governing_criterion", SmallInteger(), nullable=True),
    Column("max_utilisation", Float(), nullable=True),
    Column("in_domain", Boolean(), nullable=False),
    Column("monitored", Boolean(), nullable=False),
    Column("model_version", String(64), nullable=False),
    Column("client_passage_id", String(128), nullable=True),
    #: sha256 of the canonical request (only with a client_passage_id), to recognise a retry.
    Column("request_sha256", LargeBinary(32), nullable=True),
    #: The answer's parts shared by many passages (app.passage_codec): model, units, limits.
    Column("context_id", BigInteger(), ForeignKey("passage_contexts.id"), nullable=False),
    *[Column(name, Float(), nullable=True) for name in KNOWN_FEATURE_COLUMNS],
    *[Column(response_column(o, k), Float(), nullable=True)
      for o in OUTPUT_NAMES for k in RESPONSE_COLUMN_KINDS],
    #: The rest of the answer, packed (app.passage_codec): spreads, intervals, residuals,
    #: the verdict's reason, warnings and anomalies.
    Column("detail", LargeBinary(), nullable=False),
    # (migration 0007 leaves the trailing seq out on SQLite, whose indexes end with it anyway)
    Index("ux_passages_id", "id", unique=True),
    Index("ux_passages_client_id", "bridge_id", "client_passage_id", unique=True),
    # storage order (everything, one bridge)
    Index("ix_passages_bridge_seq", "bridge_id", "seq"),
    # passage-time order (any time, verdict or criterion filter, alone or with a bridge)
    Index("ix_passages_passed", "passed_at", "seq"),
    Index("ix_passages_bridge_passed", "bridge_id", "passed_at", "seq"),
    Index("ix_passages_verdict_passed", "verdict", "passed_at", "seq"),
    Index("ix_passages_bridge_verdict_passed", "bridge_id", "verdict", "passed_at", "seq"),
    Index("ix_passages_governing_passed", "governing_criterion", "passed_at", "seq"),
    Index("ix_passages_bridge_governing_passed", "bridge_id", "governing_criterion",
          "passed_at", "seq"),
    # a seq is never handed out twice (SQLite would reuse a deleted highest rowid)
    sqlite_autoincrement=True,
)


def _rollup_table(name: str, key: str) -> Table:
    """A rollup of the stored passages (app.passage_rollup): per bridge and UTC ``key``
    (hour or day) with passages, the passage count, the count per verdict, and per summary
    quantity (each output's utilisation and measured value) the number of values, their
    maximum and, packed in ``histograms``, their log-binned histogram. Kept when the archive
    deletes the passages."""
    return Table(
        name,
        Base.metadata,
        Column("bridge_id", String(64), primary_key=True),
        #: Start of the hour or day (UTC).
        Column(key, UtcTimestamp(), primary_key=True),
        Column("passages", Integer(), nullable=False),
        *[Column(f"n_{v}", Integer(), nullable=False) for v in VERDICTS],
        *[Column(f"n_{response_column(o, k)}", Integer(), nullable=False)
          for o in OUTPUT_NAMES for k in ("utilisation", "measured")],
        *[Column(f"max_{response_column(o, k)}", Float(), nullable=True)
          for o in OUTPUT_NAMES for k in ("utilisation", "measured")],
        Column("histograms", LargeBinary(), nullable=False),
        # the rows are the primary-key b-tree (no rowid and a second copy of the key)
        sqlite_with_rowid=False,
    )


#: Per bridge and UTC hour, written by the passage writer in each commit.
passage_rollups_table = _rollup_table("passage_rollups", "hour")
#: Per bridge and UTC day: the sum of the day's hours (a year's daily summary reads 365 rows).
passage_rollups_daily_table = _rollup_table("passage_rollups_daily", "day")


class PassageContextRow(Base):
    """The parts of passage answers shared by many passages (model id, input names, each
    response's name, unit, skill, limit and basis), addressed by the hash of their content."""

    __tablename__ = "passage_contexts"

    id: Mapped[int] = mapped_column(BigInteger, primary_key=True, autoincrement=False)
    body: Mapped[dict[str, Any]] = mapped_column(JSON)


passage_contexts_table: Table = PassageContextRow.__table__  # type: ignore[assignment]


class JobRow(Base):
    """A retrain job; progress and status are written by the worker process."""

    __tablename__ = "jobs"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    bridge_id: Mapped[str] = mapped_column(ForeignKey("bridges.id"))
    status: Mapped[str] = mapped_column(String(16))
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    message: Mapped[str] = mapped_column(Text, default="")
    params: Mapped[dict[str, Any]] = mapped_column(JSON)
    version: Mapped[str] = mapped_column(String(64))
    metrics: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    #: The activation gate's result of a succeeded or rejected job (migration 0003).
    gate: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)

    __table_args__ = (
        Index(
            "ux_jobs_one_active_per_bridge",
            "bridge_id",
            unique=True,
            sqlite_where=text("status IN ('queued', 'running')"),
            postgresql_where=text("status IN ('queued', 'running')"),
        ),
    )


class DriftTestRow(Base):
    """Two-sided CUSUM statistics of one bridge's output (app.monitoring.cusum)."""

    __tablename__ = "drift_tests"

    bridge_id: Mapped[str] = mapped_column(ForeignKey("bridges.id"), primary_key=True)
    output: Mapped[str] = mapped_column(String(64), primary_key=True)
    upper: Mapped[float] = mapped_column(Float)
    lower: Mapped[float] = mapped_column(Float)
    n_passages: Mapped[int] = mapped_column(Integer)
    last_z: Mapped[float | None] = mapped_column(Float, nullable=True)
    updated_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))


class AlertRow(Base):
    """A drift test that crossed its threshold; open until acknowledged.

    Later crossings of the same bridge, output and direction while it is open count in
    ``n_crossings`` instead of opening another alert.
    """

    __tablename__ = "alerts"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    bridge_id: Mapped[str] = mapped_column(ForeignKey("bridges.id"))
    output: Mapped[str] = mapped_column(String(64))
    direction: Mapped[str] = mapped_column(String(8))
    statistic: Mapped[float] = mapped_column(Float)
    threshold: Mapped[float] = mapped_column(Float)
    passage_id: Mapped[str] = mapped_column(String(32))
    passed_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    raised_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    n_crossings: Mapped[int] = mapped_column(Integer)
    last_passage_id: Mapped[str] = mapped_column(String(32))
    last_crossed_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    acknowledged_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True),
                                                             nullable=True)
    acknowledgement_note: Mapped[str | None] = mapped_column(Text, nullable=True)

    __table_args__ = (Index("ix_alerts_bridge_raised", "bridge_id", "raised_at"),)


class StatePosteriorRow(Base):
    """Checkpoint of a bridge's accumulated likelihood of E and damping (app.monitoring).

    ``accumulators`` holds float64 bytes of shape ``(len(outputs), 3, n_e, n_damping)``;
    passages with ``seq > last_seq`` are not in it and are replayed at start-up.
    """

    __tablename__ = "state_posteriors"

    bridge_id: Mapped[str] = mapped_column(ForeignKey("bridges.id"), primary_key=True)
    model_version: Mapped[str] = mapped_column(String(64))
    started_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    last_seq: Mapped[int] = mapped_column(BigInteger().with_variant(Integer(), "sqlite"))
    n_passages: Mapped[int] = mapped_column(Integer)
    updated_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    outputs: Mapped[list[str]] = mapped_column(JSON)
    accumulators: Mapped[bytes] = mapped_column(LargeBinary)


class StateAdoptionRow(Base):
    """A learnt state an admin made the bridge's inspected state, and the state it replaced."""

    __tablename__ = "state_adoptions"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    bridge_id: Mapped[str] = mapped_column(ForeignKey("bridges.id"))
    adopted_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    model_version: Mapped[str] = mapped_column(String(64))
    n_passages: Mapped[int] = mapped_column(Integer)
    previous: Mapped[dict[str, float]] = mapped_column(JSON)
    adopted: Mapped[dict[str, float]] = mapped_column(JSON)
    note: Mapped[str | None] = mapped_column(Text, nullable=True)

    __table_args__ = (Index("ix_state_adoptions_bridge", "bridge_id", "adopted_at"),)


class ApiKeyRow(Base):
    """A client's API key: its sha256 (the key itself is shown once, never stored) and scopes."""

    __tablename__ = "api_keys"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    name: Mapped[str] = mapped_column(String(100))
    key_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    #: First characters of the key, to recognise it in listings and logs.
    prefix: Mapped[str] = mapped_column(String(16))
    scopes: Mapped[list[str]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    revoked_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)


class ServiceRevisionRow(Base):
    """Single row (``id`` 1): raised with every change that processes cache (migration 0006)."""

    __tablename__ = "service_revision"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    value: Mapped[int] = mapped_column(Integer)
