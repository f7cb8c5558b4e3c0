"""monitoring: sensor noise per bridge, drift tests, alerts, the learnt state and its adoptions

- ``bridges.sensor_noise`` (JSON): per output, the absolute and relative standard deviations
  of the measurement (``{"absolute": ..., "relative": ...}``, output units and 1); existing
  rows get the defaults below (docs/monitoring.md).
- ``drift_tests``: the two-sided CUSUM statistics per bridge and output, written in the
  transaction of every passage that feeds them, so they survive a restart.
- ``alerts``: a drift test crossing its threshold; open until an admin acknowledges it.
- ``state_posteriors``: checkpoint of the accumulated likelihood of E and damping per bridge
  (float64 array bytes) and the last passage ``seq`` it holds; passages after it are replayed.
- ``state_adoptions``: every posterior an admin made the bridge's inspected state, with the
  state it replaced.

Values are copied here on purpose: a migration must not change when app code does.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16

"""

import json
from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0005"
down_revision: str | Sequence[str] | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

#: Default sensor noise, as in app/monitoring/residuals.py on 2026-12-16.
SENSOR_NOISE = {
    "max_midspan_displacement_m": {"absolute": 1e-5, "relative": 0.02},
    "max_deck_acceleration_m_s2": {"absolute": 0.01, "relative": 0.02},
    "max_wheel_unloading_rate": {"absolute": 0.01, "relative": 0.02},
    "max_derailment_coefficient": {"absolute": 0.01, "relative": 0.02},
    "max_carbody_vertical_acceleration_m_s2": {"absolute": 0.01, "relative": 0.02},
    "max_carbody_lateral_acceleration_m_s2": {"absolute": 0.01, "relative": 0.02},
}


def upgrade() -> None:
    """Upgrade schema (``ADD COLUMN`` with a server default, then new tables)."""
    op.add_column(
        "bridges",
        sa.Column("sensor_noise", sa.JSON(), nullable=False,
                  server_default=sa.text("'" + json.dumps(SENSOR_NOISE) + "'")),
    )
    op.create_table(
        "drift_tests",
        sa.Column("bridge_id", sa.String(64), sa.ForeignKey("bridges.id"), primary_key=True),
        sa.Column("output", sa.String(64), primary_key=True),
        sa.Column("upper", sa.Float(), nullable=False),
        sa.Column("lower", sa.Float(), nullable=False),
        sa.Column("n_passages", sa.Integer(), nullable=False),
        sa.Column("last_z", sa.Float(), nullable=True),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_table(
        "alerts",
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("bridge_id", sa.String(64), sa.ForeignKey("bridges.id"), nullable=False),
        sa.Column("output", sa.String(64), nullable=False),
        sa.Column("direction", sa.String(8), nullable=False),
        sa.Column("statistic", sa.Float(), nullable=False),
        sa.Column("threshold", sa.Float(), nullable=False),
        sa.Column("passage_id", sa.String(32), nullable=False),
        sa.Column("passed_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("raised_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("n_crossings", sa.Integer(), nullable=False),
        sa.Column("last_passage_id", sa.String(32), nullable=False),
        sa.Column("last_crossed_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("acknowledged_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("acknowledgement_note", sa.Text(), nullable=True),
    )
    op.create_index("ix_alerts_bridge_raised", "alerts", ["bridge_id", "raised_at"])
    op.create_table(
        "state_posteriors",
        sa.Column("bridge_id", sa.String(64), sa.ForeignKey("bridges.id"), primary_key=True),
        sa.Column("model_version", sa.String(64), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("last_seq", sa.Integer(), nullable=False),
        sa.Column("n_passages", sa.Integer(), nullable=False),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("outputs", sa.JSON(), nullable=False),
        sa.Column("accumulators", sa.LargeBinary(), nullable=False),
    )
    op.create_table(
        "state_adoptions",
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("bridge_id", sa.String(64), sa.ForeignKey("bridges.id"), nullable=False),
        sa.Column("adopted_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("model_version", sa.String(64), nullable=False),
        sa.Column("n_passages", sa.Integer(), nullable=False),
        sa.Column("previous", sa.JSON(), nullable=False),
        sa.Column("adopted", sa.JSON(), nullable=False),
        sa.Column("note", sa.Text(), nullable=True),
    )
    op.create_index("ix_state_adoptions_bridge", "state_adoptions", ["bridge_id", "adopted_at"])


def downgrade() -> None:
    """Downgrade schema (drop the tables, then ``DROP COLUMN``, SQLite >= 3.35)."""
    op.drop_index("ix_state_adoptions_bridge", "state_adoptions")
    op.drop_table("state_adoptions")
    op.drop_table("state_posteriors")
    op.drop_index("ix_alerts_bridge_raised", "alerts")
    op.drop_table("alerts")
    op.drop_table("drift_tests")
    op.drop_column("bridges", "sensor_noise")
