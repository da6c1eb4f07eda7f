"""The review of runs (submit, approve, return — history), and certificates as issued in
full: PDF, DCC XML and JSON each with SHA-256 and an Ed25519 signature, amendments naming
the certificate they replace, revocations as records of their own. The run state
"reviewed" becomes "submitted" (awaiting review).

Revision ID: 0015
Revises: 0014
Create Date: 2026-12-14 00:50:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0015"
down_revision: str | None = "0014"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

HISTORY = ("run_reviews", "certificate_revocations")


def upgrade() -> None:
    op.create_table(
        "run_reviews",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("action", sa.String(length=20), nullable=False),
        sa.Column("actor_id", sa.Integer(), nullable=False),
        sa.Column("comment", sa.String(), server_default="", nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["actor_id"], ["users.id"],
                                name=op.f("fk_run_reviews_actor_id_users")),
        sa.ForeignKeyConstraint(["run_id"], ["runs.id"], name=op.f("fk_run_reviews_run_id_runs")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_run_reviews")),
    )
    op.create_index(op.f("ix_run_reviews_run_id"), "run_reviews", ["run_id"], unique=False)
    op.create_table(
        "certificate_revocations",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("certificate_id", sa.Integer(), nullable=False),
        sa.Column("reason", sa.String(), nullable=False),
        sa.Column("revoked_by_id", sa.Integer(), nullable=False),
        sa.Column("revoked_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["certificate_id"], ["certificates.id"],
                                name=op.f("fk_certificate_revocations_certificate_id_certificates")),
        sa.ForeignKeyConstraint(["revoked_by_id"], ["users.id"],
                                name=op.f("fk_certificate_revocations_revoked_by_id_users")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_certificate_revocations")),
        sa.UniqueConstraint("certificate_id",
                            name=op.f("uq_certificate_revocations_certificate_id")),
    )
    with op.batch_alter_table("certificates") as batch:
        batch.add_column(sa.Column("dcc_xml", sa.LargeBinary(), nullable=True))
        batch.add_column(sa.Column("dcc_sha256", sa.String(length=64), nullable=True))
        batch.add_column(sa.Column("json_document", sa.LargeBinary(), nullable=True))
        batch.add_column(sa.Column("json_sha256", sa.String(length=64), nullable=True))
        batch.add_column(sa.Column("pdf_signature", sa.String(), nullable=True))
        batch.add_column(sa.Column("dcc_signature", sa.String(), nullable=True))
        batch.add_column(sa.Column("json_signature", sa.String(), nullable=True))
        batch.add_column(sa.Column("signing_key_id", sa.String(length=16), nullable=True))
        batch.add_column(sa.Column("replaces_id", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("amendment_reason", sa.String(), nullable=True))
        batch.create_unique_constraint(op.f("uq_certificates_replaces_id"), ["replaces_id"])
        batch.create_foreign_key(op.f("fk_certificates_replaces_id_certificates"),
                                 "certificates", ["replaces_id"], ["id"])
    op.execute("UPDATE runs SET state = 'submitted' WHERE state = 'reviewed'")
    postgresql = op.get_bind().dialect.name == "postgresql"
    for table in HISTORY:
        for operation in ("UPDATE", "DELETE"):
            name = f"{table}_no_{operation.lower()}"
            if postgresql:
                op.execute(f"CREATE TRIGGER {name} BEFORE {operation} ON {table} FOR EACH ROW "
                           "EXECUTE FUNCTION gausslab_refuse_change()")
            else:
                op.execute(f"CREATE TRIGGER {name} BEFORE {operation} ON {table} FOR EACH ROW "
                           f"BEGIN SELECT RAISE(ABORT, '{table} rows are immutable'); END")
        if postgresql:
            op.execute(f"CREATE TRIGGER {table}_no_truncate BEFORE TRUNCATE ON {table} "
                       "FOR EACH STATEMENT EXECUTE FUNCTION gausslab_refuse_change()")


def downgrade() -> None:
    postgresql = op.get_bind().dialect.name == "postgresql"
    for table in HISTORY:
        for operation in ("update", "delete") + (("truncate",) if postgresql else ()):
            op.execute(f"DROP TRIGGER {table}_no_{operation}"
                       + (f" ON {table}" if postgresql else ""))
    op.execute("UPDATE runs SET state = 'reviewed' WHERE state = 'submitted'")
    with op.batch_alter_table("certificates") as batch:
        batch.drop_constraint(op.f("fk_certificates_replaces_id_certificates"),
                              type_="foreignkey")
        batch.drop_constraint(op.f("uq_certificates_replaces_id"), type_="unique")
        for column in ("amendment_reason", "replaces_id", "signing_key_id", "json_signature",
                       "dcc_signature", "pdf_signature", "json_sha256", "json_document",
                       "dcc_sha256", "dcc_xml"):
            batch.drop_column(column)
    op.drop_table("certificate_revocations")
    op.drop_index(op.f("ix_run_reviews_run_id"), table_name="run_reviews")
    op.drop_table("run_reviews")
