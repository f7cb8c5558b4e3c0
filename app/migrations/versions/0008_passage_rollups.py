"""passage rollups: an hourly rollup of the stored passages for summaries (issue 14)

- ``passage_rollups``: per bridge and UTC hour with passages, the passage count, the count
  per verdict, and per summary quantity (each output's utilisation and measured value) the
  number of values, their maximum and their log-binned histogram (app.passage_rollup), filled
  from the stored passages (read in chunks). On SQLite the table is its primary-key b-tree
  (WITHOUT ROWID). Passages archived before this revision are in no rollup.

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-17

"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

from app.passage_rollup import rebuild_hours

# revision identifiers, used by Alembic.
revision: str = "0008"
down_revision: str | Sequence[str] | None = "0007"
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
        "passage_rollups",
        sa.Column("bridge_id", sa.String(64), primary_key=True),
        sa.Column("hour", sa.BigInteger() if sqlite else sa.DateTime(timezone=True),
                  primary_key=True),
        sa.Column("passages", sa.Integer(), nullable=False),
        *[sa.Column(f"n_{v}", sa.Integer(), nullable=False) for v in _VERDICTS],
        *[sa.Column(f"n_{q}", sa.Integer(), nullable=False) for q in _QUANTITIES],
        *[sa.Column(f"max_{q}", sa.Float(), nullable=True) for q in _QUANTITIES],
        sa.Column("histograms", sa.LargeBinary(), nullable=False),
        sqlite_with_rowid=False,
    )
    rebuild_hours(op.get_bind())


def downgrade() -> None:
    op.drop_table("passage_rollups")
