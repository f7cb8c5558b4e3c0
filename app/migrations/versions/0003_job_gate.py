"""retrain jobs record the activation gate's result

Adds a nullable JSON column ``gate`` to ``jobs``: the gate's verdict on the candidate
(metrics, reasons, the active model compared with) of succeeded and rejected jobs. Existing
jobs get NULL. The new terminal status ``rejected`` needs no schema change (``status`` is a
16-character string; the partial unique index covers only queued/running).

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16

"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0003"
down_revision: str | Sequence[str] | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Upgrade schema (plain ``ADD COLUMN`` of a nullable column, no batch table copy)."""
    op.add_column("jobs", sa.Column("gate", sa.JSON(), nullable=True))


def downgrade() -> None:
    """Downgrade schema (``DROP COLUMN``, SQLite >= 3.35); jobs that were ``rejected`` become
    ``failed`` with their reasons lost, so an older service still reads every status."""
    jobs = sa.table("jobs", sa.column("status", sa.String), sa.column("error", sa.Text))
    op.execute(
        jobs.update()
        .where(jobs.c.status == "rejected")
        .values(status="failed", error="rejected by the activation gate")
    )
    op.drop_column("jobs", "gate")
