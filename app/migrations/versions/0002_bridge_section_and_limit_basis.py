"""bridge cross-section properties, recorded limit bases, sane limits

Adds simcore's ``BridgeConfig`` section properties to ``bridges`` (existing rows get the
paper's values), a ``limit_basis`` JSON column (recorded basis texts; ``{}`` for existing
rows) and resets any stored limit outside the sane range the service now enforces (0001
allowed e.g. a 1e-320 deflection ratio, which made every utilisation infinite) to its code
value, recording why in ``limit_basis``.

Values are copied here on purpose: a migration must not change when app code does.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-16

"""

import math
from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0002"
down_revision: str | Sequence[str] | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

#: Paper values (simcore BridgeConfig defaults on 2026-12-16).
SECTION_DEFAULTS = {
    "poisson_ratio": 0.2,
    "area_m2": 8.494,
    "inertia_vertical_m4": 6.78,
    "inertia_lateral_m4": 80.296,
    "torsion_constant_m4": 11.5,
    "density_kg_m3": 2500.0,
    "extra_mass_kg_m": 16000.0,
    "track_eccentricity_m": 2.5,
    "deck_width_m": 13.1,
    "rail_height_above_shear_centre_m": 1.3,
}

#: name: (code value, low, high) as in app/limits.py on 2026-12-16.
LIMITS = {
    "deflection_ratio": (1 / 1600, 1e-4, 1e-2),
    "deck_acceleration_m_s2": (5.0, 0.5, 20.0),
    "derailment_coefficient": (0.8, 0.1, 2.0),
    "wheel_unloading_rate": (0.6, 0.1, 1.0),
    "carbody_vertical_acceleration_m_s2": (1.3, 0.1, 10.0),
    "carbody_lateral_acceleration_m_s2": (1.0, 0.1, 10.0),
}


def _sane(value: object, low: float, high: float) -> bool:
    return (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and low <= value <= high
    )


def upgrade() -> None:
    """Upgrade schema.

    Plain ``ADD COLUMN`` with a server default, no batch table copy: recreating ``bridges``
    would fail on SQLite while ``models`` and ``jobs`` rows reference it (foreign keys on).
    The server defaults stay (they equal the paper's values).
    """
    for name, default in SECTION_DEFAULTS.items():
        op.add_column(
            "bridges",
            sa.Column(name, sa.Float(), nullable=False, server_default=sa.text(repr(default))),
        )
    op.add_column(
        "bridges",
        sa.Column("limit_basis", sa.JSON(), nullable=False, server_default=sa.text("'{}'")),
    )

    bridges = sa.table(
        "bridges", sa.column("id", sa.String), sa.column("limits", sa.JSON),
        sa.column("limit_basis", sa.JSON),
    )
    conn = op.get_bind()
    for bridge_id, limits in conn.execute(sa.select(bridges.c.id, bridges.c.limits)).all():
        limits = dict(limits or {})
        basis = {}
        for name, (code, low, high) in LIMITS.items():
            value = limits.get(name)
            if not _sane(value, low, high):
                limits[name] = code
                basis[name] = (
                    f"reset to the code value {code:g} by migration 0002: stored value "
                    f"{value!r} outside [{low:g}, {high:g}]"
                )
        if basis:
            conn.execute(
                bridges.update()
                .where(bridges.c.id == bridge_id)
                .values(limits=limits, limit_basis=basis)
            )


def downgrade() -> None:
    """Downgrade schema (``DROP COLUMN``, SQLite >= 3.35; limits reset by the upgrade stay)."""
    op.drop_column("bridges", "limit_basis")
    for name in reversed(SECTION_DEFAULTS):
        op.drop_column("bridges", name)
