"""Inter-laboratory comparisons: a comparison and each laboratory's entry per measurand.

Revision ID: 0014
Revises: 0013
Create Date: 2026-12-14 01:25:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0014"
down_revision: str | None = "0013"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "comparisons",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("title", sa.String(length=200), nullable=False),
        sa.Column("quantity", sa.String(length=100), nullable=False),
        sa.Column("unit", sa.String(length=20), nullable=False),
        sa.Column("description", sa.String(), server_default="", nullable=False),
        sa.Column("created_by_id", sa.Integer(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["created_by_id"], ["users.id"],
                                name=op.f("fk_comparisons_created_by_id_users")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_comparisons")),
        sa.UniqueConstraint("title", name=op.f("uq_comparisons_title")),
    )
    op.create_table(
        "comparison_entries",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("comparison_id", sa.Integer(), nullable=False),
        sa.Column("measurand", sa.String(length=100), nullable=False),
        sa.Column("laboratory", sa.String(length=200), nullable=False),
        sa.Column("method", sa.String(length=300), nullable=False),
        sa.Column("value", sa.Double(), nullable=False),
        sa.Column("expanded_uncertainty", sa.Double(), nullable=False),
        sa.Column("coverage_factor", sa.Double(), nullable=False),
        sa.Column("is_reference", sa.Boolean(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=True),
        sa.Column("note", sa.String(), server_default="", nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["comparison_id"], ["comparisons.id"],
                                name=op.f("fk_comparison_entries_comparison_id_comparisons")),
        sa.ForeignKeyConstraint(["run_id"], ["runs.id"],
                                name=op.f("fk_comparison_entries_run_id_runs")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_comparison_entries")),
    )
    op.create_index(op.f("ix_comparison_entries_comparison_id"), "comparison_entries",
                    ["comparison_id"], unique=False)


def downgrade() -> None:
    op.drop_index(op.f("ix_comparison_entries_comparison_id"), table_name="comparison_entries")
    op.drop_table("comparison_entries")
    op.drop_table("comparisons")
