"""Index samples by (run_id, channel, time) for time-record fetches and decimation.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-13 21:57:00
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_index(
        "ix_samples_run_id_channel_time", "samples", ["run_id", "channel", "time"], unique=False
    )


def downgrade() -> None:
    op.drop_index("ix_samples_run_id_channel_time", table_name="samples")
