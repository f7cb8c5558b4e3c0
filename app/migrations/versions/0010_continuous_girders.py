"""bridges may be continuous girders of 2 or 3 spans (issue 13, item 2)

- ``bridges.spans_m``: JSON list of the span lengths (m, left to right) of a continuous
  girder; null for a simply supported girder of ``span_m``. Existing rows keep null: every
  bridge stored so far is a single span. A continuous girder stores the sum of its spans, the
  length between its end supports, in ``span_m`` (the column stays NOT NULL: relaxing it on
  SQLite would recreate ``bridges``, which fails while other tables reference it, see 0002).

The downgrade refuses while a continuous girder is stored: 0009 knows single spans only, and
keeping the row as one span of the total length would change its physics and its limits.

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-17

"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0010"
down_revision: str | Sequence[str] | None = "0009"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Upgrade schema (plain ``ADD COLUMN``, nullable)."""
    op.add_column("bridges", sa.Column("spans_m", sa.JSON(), nullable=True))


def downgrade() -> None:
    """Downgrade schema (``DROP COLUMN``, SQLite >= 3.35).

    Raises
    ------
    RuntimeError
        A continuous girder is stored (its ids are named; delete those bridges first).
    """
    bridges = sa.table("bridges", sa.column("id", sa.String), sa.column("spans_m", sa.JSON))
    continuous = op.get_bind().execute(
        sa.select(bridges.c.id).where(bridges.c.spans_m.is_not(None)).order_by(bridges.c.id)
    ).scalars().all()
    if continuous:
        raise RuntimeError(
            "cannot downgrade below 0010 while continuous girders are stored (revision 0009 "
            f"knows single spans only): {', '.join(continuous)}"
        )
    op.drop_column("bridges", "spans_m")
