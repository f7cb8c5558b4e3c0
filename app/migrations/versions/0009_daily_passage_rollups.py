"""daily passage rollups: a year's daily summary reads 365 rows, not 8,760 (issue 14)

- ``passage_rollups_daily``: per bridge and UTC day with passages, the same columns as the
  hourly ``passage_rollups`` (app.passage_rollup), filled as the sums of the stored hourly
  rows, so archived hours are included. On SQLite the table is its primary-key b-tree
  (WITHOUT ROWID).

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-17

"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

from app.passage_rollup import rebuild_days

# revision identifiers, used by Alembic.
revision: str = "0009"
down_revision: str | Sequence[str] | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_OUTPUTS = (
    "max_midspan_displacement_m",
    "max_deck_acceleration_m_s2",
    "max_wheel_unloading_rate",
    "max_derailment_coefficient",
    "max_carbody_vertical_acceleration_m_s2",
    "max_carbody_lateral_acceleration_m_s2",
)
_VERDICTS = ("pass", "warning", "fail", "unknown")
_QUANTITIES = tuple(f"{o}_{k}" for o in _OUTPUTS for k in ("utilisation", "measured"))


def upgrade() -> None:
    sqlite = op.get_bind().dialect.name == "sqlite"
    op.create_table(
        "passage_rollups_daily",
        sa.Column("bridge_id", sa.String(64), primary_key=True),
        sa.Column("day", sa.BigInteger() if sqlite else sa.DateTime(timezone=True),
                  primary_key=True),
        sa.Column("passages", sa.Integer(), nullable=False),
        *[sa.Column(f"n_{v}", sa.Integer(), nullable=False) for v in _VERDICTS],
        *[sa.Column(f"n_{q}", sa.Integer(), nullable=False) for q in _QUANTITIES],
        *[sa.Column(f"max_{q}", sa.Float(), nullable=True) for q in _QUANTITIES],
        sa.Column("histograms", sa.LargeBinary(), nullable=False),
        sqlite_with_rowid=False,
    )
    rebuild_days(op.get_bind())


def downgrade() -> None:
    op.drop_table("passage_rollups_daily")
