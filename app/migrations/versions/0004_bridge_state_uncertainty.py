"""bridges record the uncertainty of their inspected state

Adds ``elastic_modulus_std_pa`` (Pa) and ``damping_ratio_std`` (1) to ``bridges``: the standard
deviations of the inspection estimates of E and damping, the same for every passage. Existing
rows get the coefficients of variation of the paper's Table 3: ``0.08 * elastic_modulus_pa``
and ``0.15 * damping_ratio`` (2.76e9 Pa and 0.003 for the paper's 34.5 GPa and 0.02).

Values are copied here on purpose: a migration must not change when app code does.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16

"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0004"
down_revision: str | Sequence[str] | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

#: std column: (mean column, coefficient of variation, server default = the paper bridge's
#: std), as in app/schemas/bridges.py on 2026-12-16.
STDS = {
    "elastic_modulus_std_pa": ("elastic_modulus_pa", 0.08, 2.76e9),
    "damping_ratio_std": ("damping_ratio", 0.15, 0.003),
}


def upgrade() -> None:
    """Upgrade schema.

    Plain ``ADD COLUMN ... NOT NULL`` with a server default, then one ``UPDATE`` sets every
    existing row from its own mean; no batch table copy, for the reason given in 0002
    (recreating ``bridges`` fails on SQLite while ``models`` and ``jobs`` rows reference it).
    The server defaults stay: they are the paper bridge's values, and the service always
    writes both columns itself.
    """
    for name, (_mean, _cov, default) in STDS.items():
        op.add_column(
            "bridges",
            sa.Column(name, sa.Float(), nullable=False, server_default=sa.text(repr(default))),
        )
    bridges = sa.table(
        "bridges",
        sa.column("elastic_modulus_pa", sa.Float), sa.column("damping_ratio", sa.Float),
        *(sa.column(name, sa.Float) for name in STDS),
    )
    op.execute(
        bridges.update().values(
            {name: cov * bridges.c[mean] for name, (mean, cov, _default) in STDS.items()}
        )
    )


def downgrade() -> None:
    """Downgrade schema (``DROP COLUMN``, SQLite >= 3.35)."""
    for name in reversed(STDS):
        op.drop_column("bridges", name)
