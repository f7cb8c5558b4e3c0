"""SQLAlchemy tables: bridges, models, passages, jobs (schema owned by Alembic)."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import JSON, DateTime, Float, ForeignKey, Index, Integer, String, Text, text
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

#: Job states; ``queued`` and ``running`` are "active" (one per bridge at a time); ``succeeded``,
#: ``rejected`` and ``failed`` are terminal (``app.vocab.JobStatus``).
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
    span_m: Mapped[float] = mapped_column(Float)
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


class PassageRow(Base):
    """One evaluated train passage; ``answer`` is the exact JSON acknowledged to the client."""

    __tablename__ = "passages"

    seq: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    id: Mapped[str] = mapped_column(String(32), unique=True)
    bridge_id: Mapped[str] = mapped_column(String(64))
    passed_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    verdict: Mapped[str] = mapped_column(String(16))
    client_passage_id: Mapped[str | None] = mapped_column(String(128), nullable=True)
    request_sha256: Mapped[str] = mapped_column(String(64))
    answer: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))

    __table_args__ = (
        Index("ix_passages_bridge_passed", "bridge_id", "passed_at"),
        Index("ux_passages_client_id", "bridge_id", "client_passage_id", unique=True),
    )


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
