"""Sharing a deployment: owners and priorities of studies and sweeps, and named tokens.

Rows from before this revision were submitted with the one token there was, the admin's, so
they belong to "admin"; every priority starts at 0. Tokens keep only a KDF hash of their
secret.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-15
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | Sequence[str] | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    for table in ("sweeps", "studies"):
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("owner", sa.String(64), nullable=False,
                                       server_default="admin"))
            batch.add_column(sa.Column("priority", sa.Integer(), nullable=False,
                                       server_default="0"))
    op.create_table(
        "tokens",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("name", sa.String(64), nullable=False, unique=True),
        sa.Column("secret_hash", sa.String(255), nullable=False),
        sa.Column("read_only", sa.Boolean(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("revoked_at", sa.DateTime(timezone=True), nullable=True),
    )


def downgrade() -> None:
    op.drop_table("tokens")
    for table in ("sweeps", "studies"):
        with op.batch_alter_table(table) as batch:
            batch.drop_column("priority")
            batch.drop_column("owner")
