"""Resumable, pausable runs: checkpoints, heartbeats, step status and run events.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-13 22:10:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("runs") as batch:
        batch.add_column(sa.Column("pause_requested_at", sa.DateTime(timezone=True), nullable=True))
        batch.add_column(
            sa.Column("checkpoint", sa.Integer(), nullable=False, server_default="0")
        )
        batch.add_column(sa.Column("resumes", sa.Integer(), nullable=False, server_default="0"))
        batch.add_column(sa.Column("heartbeat_at", sa.DateTime(timezone=True), nullable=True))
        batch.add_column(sa.Column("worker", sa.String(length=200), nullable=True))
    with op.batch_alter_table("run_steps") as batch:
        batch.add_column(
            sa.Column("status", sa.String(length=20), nullable=False, server_default="complete")
        )
        batch.add_column(sa.Column("note", sa.Text(), nullable=True))
    op.create_table(
        "run_events",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("time", sa.DateTime(timezone=True), nullable=False),
        sa.Column("kind", sa.String(length=40), nullable=False),
        sa.Column("message", sa.Text(), nullable=False),
        sa.Column("step", sa.Integer(), nullable=True),
        sa.Column("repetition", sa.Integer(), nullable=True),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f("fk_run_events_run_id_runs"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_run_events")),
    )
    op.create_index("ix_run_events_run_id_id", "run_events", ["run_id", "id"])
    # Run events are part of the record, like samples: never changed or removed.
    if op.get_bind().dialect.name == "postgresql":
        for operation in ("UPDATE", "DELETE"):
            op.execute(
                f"CREATE TRIGGER run_events_no_{operation.lower()} BEFORE {operation} ON "
                "run_events FOR EACH ROW EXECUTE FUNCTION gausslab_refuse_change()"
            )
    else:
        for operation in ("UPDATE", "DELETE"):
            op.execute(
                f"CREATE TRIGGER run_events_no_{operation.lower()} BEFORE {operation} ON "
                "run_events FOR EACH ROW BEGIN SELECT RAISE(ABORT, 'run_events rows are "
                "immutable'); END"
            )


def downgrade() -> None:
    for operation in ("update", "delete"):
        if op.get_bind().dialect.name == "postgresql":
            op.execute(f"DROP TRIGGER run_events_no_{operation} ON run_events")
        else:
            op.execute(f"DROP TRIGGER run_events_no_{operation}")
    op.drop_index("ix_run_events_run_id_id", table_name="run_events")
    op.drop_table("run_events")
    with op.batch_alter_table("run_steps") as batch:
        batch.drop_column("note")
        batch.drop_column("status")
    with op.batch_alter_table("runs") as batch:
        for column in ("worker", "heartbeat_at", "resumes", "checkpoint", "pause_requested_at"):
            batch.drop_column(column)
