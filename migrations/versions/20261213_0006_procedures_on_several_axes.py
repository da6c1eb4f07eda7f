"""Procedures on several axes (orthogonality, magnetometer, ambient survey): a run's axis is
optional and every step records the current of each axis.

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-13 22:30:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("runs") as batch:
        batch.alter_column("axis_id", existing_type=sa.Integer(), nullable=True)
    with op.batch_alter_table("run_steps") as batch:
        batch.alter_column("commanded_current_a", existing_type=sa.Float(), nullable=True)
        batch.add_column(sa.Column("currents", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("run_steps") as batch:
        batch.drop_column("currents")
        batch.alter_column("commanded_current_a", existing_type=sa.Float(), nullable=False)
    with op.batch_alter_table("runs") as batch:
        batch.alter_column("axis_id", existing_type=sa.Integer(), nullable=False)
