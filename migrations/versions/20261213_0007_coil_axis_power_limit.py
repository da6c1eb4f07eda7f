"""Coil axes may carry a power rating: sequences are refused beyond it.

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-13 22:40:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("coil_axes") as batch:
        batch.add_column(sa.Column("max_power_w", sa.Float(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("coil_axes") as batch:
        batch.drop_column("max_power_w")
