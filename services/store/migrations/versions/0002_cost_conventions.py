"""Cost conventions: how a study combines its rollouts' cost terms, stored with it.

`cost_convention` is "paper" (eq. 12 of the seed: every term a time average) or "original"
(what the authors' code computed: the goal term a time-weighted sum); `cost_weights` maps each
term used to its weight. Rows from before this revision were scored by eq. 12 with every term
at weight 1, so they get exactly that.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-15
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | Sequence[str] | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

EQ12_WEIGHTS = '{"tracking": 1.0, "goal": 1.0, "energy": 1.0}'


def upgrade() -> None:
    for table in ("sweeps", "studies"):
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("cost_convention", sa.String(16), nullable=False,
                                       server_default="paper"))
            batch.add_column(sa.Column("cost_weights", sa.JSON(), nullable=False,
                                       server_default=EQ12_WEIGHTS))


def downgrade() -> None:
    for table in ("sweeps", "studies"):
        with op.batch_alter_table(table) as batch:
            batch.drop_column("cost_weights")
            batch.drop_column("cost_convention")
