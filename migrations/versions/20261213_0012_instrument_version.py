"""Instruments carry a version: an edit made on a stale copy is refused (409), so
concurrent edits never lose an update.

Revision ID: 0012
Revises: 0011
Create Date: 2026-12-13 23:55:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0012"
down_revision: str | None = "0011"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("instruments") as batch:
        batch.add_column(sa.Column("version", sa.Integer(), nullable=False, server_default="1"))


def downgrade() -> None:
    with op.batch_alter_table("instruments") as batch:
        batch.drop_column("version")
