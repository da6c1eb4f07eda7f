"""Instruments as an accredited lab keeps them: a status, a calibration interval, the
calibration certificates received, and the instruments each run used (traceability).

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-13 23:55:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0011"
down_revision: str | None = "0010"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("instruments") as batch:
        batch.add_column(sa.Column("status", sa.String(length=30), server_default="active",
                                   nullable=False))
        batch.add_column(sa.Column("calibration_interval_days", sa.Integer(), nullable=True))
    op.create_table(
        "instrument_certificates",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("instrument_id", sa.Integer(), nullable=False),
        sa.Column("issuer", sa.String(length=200), nullable=False),
        sa.Column("certificate_number", sa.String(length=100), nullable=False),
        sa.Column("calibration_date", sa.Date(), nullable=False),
        sa.Column("due_date", sa.Date(), nullable=False),
        sa.Column("values", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["instrument_id"], ["instruments.id"],
                                name=op.f("fk_instrument_certificates_instrument_id_instruments")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_instrument_certificates")),
        sa.UniqueConstraint("issuer", "certificate_number",
                            name=op.f("uq_instrument_certificates_issuer")),
    )
    op.create_index(op.f("ix_instrument_certificates_instrument_id"), "instrument_certificates",
                    ["instrument_id"], unique=False)
    op.create_table(
        "run_instruments",
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("instrument_id", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(["run_id"], ["runs.id"], ondelete="CASCADE",
                                name=op.f("fk_run_instruments_run_id_runs")),
        sa.ForeignKeyConstraint(["instrument_id"], ["instruments.id"],
                                name=op.f("fk_run_instruments_instrument_id_instruments")),
        sa.PrimaryKeyConstraint("run_id", "instrument_id", name=op.f("pk_run_instruments")),
    )
    op.create_index(op.f("ix_run_instruments_instrument_id"), "run_instruments",
                    ["instrument_id"], unique=False)


def downgrade() -> None:
    op.drop_index(op.f("ix_run_instruments_instrument_id"), table_name="run_instruments")
    op.drop_table("run_instruments")
    op.drop_index(op.f("ix_instrument_certificates_instrument_id"),
                  table_name="instrument_certificates")
    op.drop_table("instrument_certificates")
    with op.batch_alter_table("instruments") as batch:
        batch.drop_column("calibration_interval_days")
        batch.drop_column("status")
