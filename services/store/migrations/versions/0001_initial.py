"""Initial schema: sweeps, studies, rollouts (with lease columns) and replays.

Revision ID: 0001
Revises:
Create Date: 2026-12-12
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0001"
down_revision: str | Sequence[str] | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


_COSTS = ("energy", "t_end", "j_c", "rel_total", "rel_tracking", "rel_goal", "rel_energy")


def _ts(name: str, nullable: bool = True) -> sa.Column:
    return sa.Column(name, sa.DateTime(timezone=True), nullable=nullable)


def upgrade() -> None:
    op.create_table(
        "sweeps",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("name", sa.String(200), nullable=False),
        sa.Column("scenario", sa.String(32), nullable=False),
        sa.Column("solvers", sa.JSON(), nullable=False),
        sa.Column("targets", sa.JSON(), nullable=False),
        _ts("created_at", nullable=False),
    )
    op.create_table(
        "studies",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "sweep_id", sa.Integer(), sa.ForeignKey("sweeps.id", ondelete="CASCADE"), nullable=True
        ),
        sa.Column("name", sa.String(200), nullable=False),
        sa.Column("scenario", sa.String(32), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.Column("solver", sa.String(16), nullable=False),
        sa.Column("solver_options", sa.JSON(), nullable=False),
        sa.Column("seed", sa.Integer(), nullable=False),
        sa.Column("budget", sa.Integer(), nullable=True),
        sa.Column("lower", sa.JSON(), nullable=True),
        sa.Column("upper", sa.JSON(), nullable=True),
        sa.Column("theta0", sa.JSON(), nullable=True),
        sa.Column("state", sa.String(16), nullable=False),
        sa.Column("reason", sa.Text(), nullable=True),
        sa.Column("best_index", sa.Integer(), nullable=True),
        sa.Column("case", sa.String(24), nullable=True),
        _ts("created_at", nullable=False),
        _ts("updated_at", nullable=False),
        _ts("finished_at"),
    )
    op.create_index("ix_studies_state", "studies", ["state"])
    op.create_index("ix_studies_sweep_state", "studies", ["sweep_id", "state"])
    op.create_table(
        "rollouts",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "study_id",
            sa.Integer(),
            sa.ForeignKey("studies.id", ondelete="CASCADE"),
            nullable=False,
        ),
        sa.Column("index", sa.Integer(), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("theta", sa.JSON(), nullable=False),
        sa.Column("state", sa.String(16), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("lease_owner", sa.String(200), nullable=True),
        _ts("heartbeat_at"),
        _ts("enqueued_at"),
        _ts("started_at"),
        _ts("finished_at"),
        sa.Column("tracking", sa.JSON(), nullable=True),
        sa.Column("goal", sa.JSON(), nullable=True),
        *(sa.Column(name, sa.Float(), nullable=True) for name in _COSTS),
        *(sa.Column(name, sa.Boolean(), nullable=True) for name in ("attained", "stood", "fell")),
        sa.Column("wall_s", sa.Float(), nullable=True),
        sa.Column("summary", sa.JSON(), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.UniqueConstraint("study_id", "index", name="uq_rollouts_study_index"),
    )
    op.create_index("ix_rollouts_state_heartbeat", "rollouts", ["state", "heartbeat_at"])
    op.create_table(
        "replays",
        sa.Column(
            "rollout_id",
            sa.Integer(),
            sa.ForeignKey("rollouts.id", ondelete="CASCADE"),
            primary_key=True,
        ),
        sa.Column("encoding", sa.String(16), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
    )


def downgrade() -> None:
    op.drop_table("replays")
    op.drop_table("rollouts")
    op.drop_table("studies")
    op.drop_table("sweeps")
