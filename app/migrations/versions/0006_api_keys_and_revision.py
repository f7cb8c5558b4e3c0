"""api keys with scopes, and the service revision every process follows

- ``api_keys``: one key per client, stored as its sha256 (never the key), with a short
  ``prefix`` to recognise it, its scopes (``ingest``, ``read``, ``admin``) and when it was
  revoked. The ``ADMIN_API_KEY`` setting stays the bootstrap admin and is not stored.
- ``service_revision``: a single row whose counter is raised in the transaction of every
  change a process caches (bridge records, activations, keys); every worker polls it and
  reloads what changed, so the database is the one source of truth.

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-16

"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0006"
down_revision: str | Sequence[str] | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Upgrade schema (two new tables; the revision row starts at 0)."""
    op.create_table(
        "api_keys",
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("name", sa.String(100), nullable=False),
        sa.Column("key_sha256", sa.String(64), nullable=False, unique=True),
        sa.Column("prefix", sa.String(16), nullable=False),
        sa.Column("scopes", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("revoked_at", sa.DateTime(timezone=True), nullable=True),
    )
    revision_table = op.create_table(
        "service_revision",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("value", sa.Integer(), nullable=False),
    )
    op.bulk_insert(revision_table, [{"id": 1, "value": 0}])


def downgrade() -> None:
    """Downgrade schema (drop both tables)."""
    op.drop_table("service_revision")
    op.drop_table("api_keys")
