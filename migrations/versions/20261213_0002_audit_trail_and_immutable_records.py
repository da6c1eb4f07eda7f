"""Audit trail, and database-enforced immutability of raw samples, issued certificates
and audit events.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-13 20:05:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# table -> the condition under which an UPDATE is refused (DELETE always is)
GUARDED = {
    "samples": "TRUE",
    "audit_events": "TRUE",
    "certificates": "OLD.sha256 <> ''",  # immutable once hashed, i.e. issued
}


def upgrade() -> None:
    op.create_table(
        "audit_events",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("actor_id", sa.Integer(), nullable=True),
        sa.Column("action", sa.String(length=40), nullable=False),
        sa.Column("entity", sa.String(length=40), nullable=False),
        sa.Column("entity_id", sa.Integer(), nullable=False),
        sa.Column("changes", sa.JSON(), nullable=False),
        sa.ForeignKeyConstraint(
            ["actor_id"], ["users.id"], name=op.f("fk_audit_events_actor_id_users")
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_audit_events")),
    )
    if op.get_bind().dialect.name == "postgresql":
        op.execute(
            """
            CREATE FUNCTION gausslab_refuse_change() RETURNS trigger AS $$
            BEGIN
              RAISE EXCEPTION '% rows are immutable (% refused)', TG_TABLE_NAME, TG_OP;
            END $$ LANGUAGE plpgsql
            """
        )
        for table, condition in GUARDED.items():
            op.execute(
                f"CREATE TRIGGER {table}_no_update BEFORE UPDATE ON {table} FOR EACH ROW "
                f"WHEN ({condition}) EXECUTE FUNCTION gausslab_refuse_change()"
            )
            op.execute(
                f"CREATE TRIGGER {table}_no_delete BEFORE DELETE ON {table} FOR EACH ROW "
                "EXECUTE FUNCTION gausslab_refuse_change()"
            )
    else:  # SQLite (the embedded demo)
        for table, condition in GUARDED.items():
            sqlite_condition = condition.replace("TRUE", "1")
            for operation in ("UPDATE", "DELETE"):
                when = f"WHEN {sqlite_condition} " if operation == "UPDATE" else ""
                op.execute(
                    f"CREATE TRIGGER {table}_no_{operation.lower()} BEFORE {operation} ON {table} "
                    f"FOR EACH ROW {when}BEGIN SELECT RAISE(ABORT, '{table} rows are immutable'); "
                    "END"
                )


def downgrade() -> None:
    for table in GUARDED:
        for operation in ("update", "delete"):
            if op.get_bind().dialect.name == "postgresql":
                op.execute(f"DROP TRIGGER {table}_no_{operation} ON {table}")
            else:
                op.execute(f"DROP TRIGGER {table}_no_{operation}")
    if op.get_bind().dialect.name == "postgresql":
        op.execute("DROP FUNCTION gausslab_refuse_change()")
    op.drop_table("audit_events")
