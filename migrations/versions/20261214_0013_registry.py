"""The lab registry: sites with their ambient surveys; coil-system geometry and calibrated
parameter versions; instrument connection, accuracy specification and certificate files;
the certificate in force per run; uncertainty-budget templates and run budgets.

Surveys, parameter versions and budget versions are history: their rows are never changed.

Revision ID: 0013
Revises: 0012
Create Date: 2026-12-14 00:31:47.728631
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0013"
down_revision: str | None = "0012"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


IMMUTABLE = ("site_surveys", "coil_parameter_sets", "budget_templates", "run_budgets")


def upgrade() -> None:
    op.create_table("sites",
    sa.Column("id", sa.Integer(), nullable=False),
    sa.Column("name", sa.String(length=200), nullable=False),
    sa.Column("location", sa.String(length=300), server_default="", nullable=False),
    sa.Column("latitude_deg", sa.Double(), nullable=True),
    sa.Column("longitude_deg", sa.Double(), nullable=True),
    sa.Column("elevation_m", sa.Double(), nullable=True),
    sa.Column("description", sa.String(), server_default="", nullable=False),
    sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    sa.Column("version", sa.Integer(), server_default="1", nullable=False),
    sa.PrimaryKeyConstraint("id", name=op.f("pk_sites")),
    sa.UniqueConstraint("name", name=op.f("uq_sites_name"))
    )
    op.create_table("budget_templates",
    sa.Column("id", sa.Integer(), nullable=False),
    sa.Column("procedure", sa.String(length=40), nullable=False),
    sa.Column("version", sa.Integer(), nullable=False),
    sa.Column("name", sa.String(length=200), nullable=False),
    sa.Column("rows", sa.JSON(), nullable=False),
    sa.Column("note", sa.String(), server_default="", nullable=False),
    sa.Column("created_by_id", sa.Integer(), nullable=True),
    sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(["created_by_id"], ["users.id"], name=op.f("fk_budget_templates_created_by_id_users")),
    sa.PrimaryKeyConstraint("id", name=op.f("pk_budget_templates")),
    sa.UniqueConstraint("procedure", "version", name=op.f("uq_budget_templates_procedure"))
    )
    op.create_table("coil_parameter_sets",
    sa.Column("id", sa.Integer(), nullable=False),
    sa.Column("coil_system_id", sa.Integer(), nullable=False),
    sa.Column("version", sa.Integer(), nullable=False),
    sa.Column("constants", sa.JSON(), nullable=False),
    sa.Column("angles", sa.JSON(), nullable=False),
    sa.Column("covariance", sa.JSON(), nullable=True),
    sa.Column("source_run_ids", sa.JSON(), nullable=False),
    sa.Column("approved_by_id", sa.Integer(), nullable=True),
    sa.Column("approved_at", sa.DateTime(timezone=True), nullable=False),
    sa.Column("note", sa.String(), server_default="", nullable=False),
    sa.ForeignKeyConstraint(["approved_by_id"], ["users.id"], name=op.f("fk_coil_parameter_sets_approved_by_id_users")),
    sa.ForeignKeyConstraint(["coil_system_id"], ["coil_systems.id"], name=op.f("fk_coil_parameter_sets_coil_system_id_coil_systems")),
    sa.PrimaryKeyConstraint("id", name=op.f("pk_coil_parameter_sets")),
    sa.UniqueConstraint("coil_system_id", "version", name=op.f("uq_coil_parameter_sets_coil_system_id"))
    )
    op.create_index(op.f("ix_coil_parameter_sets_coil_system_id"), "coil_parameter_sets", ["coil_system_id"], unique=False)
    op.create_table("run_budgets",
    sa.Column("id", sa.Integer(), nullable=False),
    sa.Column("run_id", sa.Integer(), nullable=False),
    sa.Column("version", sa.Integer(), nullable=False),
    sa.Column("template_id", sa.Integer(), nullable=True),
    sa.Column("rows", sa.JSON(), nullable=False),
    sa.Column("note", sa.String(), server_default="", nullable=False),
    sa.Column("created_by_id", sa.Integer(), nullable=True),
    sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(["created_by_id"], ["users.id"], name=op.f("fk_run_budgets_created_by_id_users")),
    sa.ForeignKeyConstraint(["run_id"], ["runs.id"], name=op.f("fk_run_budgets_run_id_runs")),
    sa.ForeignKeyConstraint(["template_id"], ["budget_templates.id"], name=op.f("fk_run_budgets_template_id_budget_templates")),
    sa.PrimaryKeyConstraint("id", name=op.f("pk_run_budgets")),
    sa.UniqueConstraint("run_id", "version", name=op.f("uq_run_budgets_run_id"))
    )
    op.create_index(op.f("ix_run_budgets_run_id"), "run_budgets", ["run_id"], unique=False)
    op.create_table("site_surveys",
    sa.Column("id", sa.Integer(), nullable=False),
    sa.Column("site_id", sa.Integer(), nullable=False),
    sa.Column("measured_at", sa.DateTime(timezone=True), nullable=False),
    sa.Column("magnitude_nt", sa.Double(), nullable=True),
    sa.Column("inclination_deg", sa.Double(), nullable=True),
    sa.Column("declination_deg", sa.Double(), nullable=True),
    sa.Column("noise_peak_to_peak_nt", sa.Double(), nullable=True),
    sa.Column("source", sa.String(length=20), nullable=False),
    sa.Column("run_id", sa.Integer(), nullable=True),
    sa.Column("note", sa.String(), server_default="", nullable=False),
    sa.Column("created_by_id", sa.Integer(), nullable=True),
    sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(["created_by_id"], ["users.id"], name=op.f("fk_site_surveys_created_by_id_users")),
    sa.ForeignKeyConstraint(["run_id"], ["runs.id"], name=op.f("fk_site_surveys_run_id_runs")),
    sa.ForeignKeyConstraint(["site_id"], ["sites.id"], name=op.f("fk_site_surveys_site_id_sites")),
    sa.PrimaryKeyConstraint("id", name=op.f("pk_site_surveys"))
    )
    op.create_index(op.f("ix_site_surveys_site_id"), "site_surveys", ["site_id"], unique=False)
    with op.batch_alter_table("coil_axes") as batch:
        batch.add_column(sa.Column("inductance_h", sa.Double(), nullable=True))
    with op.batch_alter_table("coil_systems") as batch:
        batch.add_column(sa.Column("geometry", sa.JSON(), nullable=True))
        batch.add_column(sa.Column("site_id", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("version", sa.Integer(), server_default="1", nullable=False))
        batch.create_index(op.f("ix_coil_systems_site_id"), ["site_id"], unique=False)
        batch.create_foreign_key(op.f("fk_coil_systems_site_id_sites"), "sites", ["site_id"],
                                 ["id"])
    with op.batch_alter_table("instrument_certificates") as batch:
        batch.add_column(sa.Column("file_name", sa.String(length=255), nullable=True))
        batch.add_column(sa.Column("file_media_type", sa.String(length=100), nullable=True))
        batch.add_column(sa.Column("file_sha256", sa.String(length=64), nullable=True))
        batch.add_column(sa.Column("file_content", sa.LargeBinary(), nullable=True))
    with op.batch_alter_table("instruments") as batch:
        batch.add_column(sa.Column("connection", sa.JSON(), nullable=True))
        batch.add_column(sa.Column("accuracy", sa.JSON(), nullable=True))
    with op.batch_alter_table("results") as batch:
        batch.add_column(sa.Column("budget_id", sa.Integer(), nullable=True))
        batch.create_foreign_key(op.f("fk_results_budget_id_run_budgets"), "run_budgets",
                                 ["budget_id"], ["id"])
    with op.batch_alter_table("run_instruments") as batch:
        batch.add_column(sa.Column("certificate_id", sa.Integer(), nullable=True))
        batch.create_foreign_key(
            op.f("fk_run_instruments_certificate_id_instrument_certificates"),
            "instrument_certificates", ["certificate_id"], ["id"])
    _refuse_changes(IMMUTABLE)


def _refuse_changes(tables: Sequence[str]) -> None:
    """History rows: UPDATE, DELETE (and on PostgreSQL TRUNCATE) are refused."""
    postgresql = op.get_bind().dialect.name == "postgresql"
    for table in tables:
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
    for table in IMMUTABLE:
        for operation in ("update", "delete") + (("truncate",) if postgresql else ()):
            op.execute(f"DROP TRIGGER {table}_no_{operation}"
                       + (f" ON {table}" if postgresql else ""))
    with op.batch_alter_table("run_instruments") as batch:
        batch.drop_constraint(op.f("fk_run_instruments_certificate_id_instrument_certificates"),
                              type_="foreignkey")
        batch.drop_column("certificate_id")
    with op.batch_alter_table("results") as batch:
        batch.drop_constraint(op.f("fk_results_budget_id_run_budgets"), type_="foreignkey")
        batch.drop_column("budget_id")
    with op.batch_alter_table("instruments") as batch:
        batch.drop_column("accuracy")
        batch.drop_column("connection")
    with op.batch_alter_table("instrument_certificates") as batch:
        for column in ("file_content", "file_sha256", "file_media_type", "file_name"):
            batch.drop_column(column)
    with op.batch_alter_table("coil_systems") as batch:
        batch.drop_constraint(op.f("fk_coil_systems_site_id_sites"), type_="foreignkey")
        batch.drop_index(op.f("ix_coil_systems_site_id"))
        for column in ("version", "site_id", "geometry"):
            batch.drop_column(column)
    with op.batch_alter_table("coil_axes") as batch:
        batch.drop_column("inductance_h")
    op.drop_index(op.f("ix_site_surveys_site_id"), table_name="site_surveys")
    op.drop_table("site_surveys")
    op.drop_index(op.f("ix_run_budgets_run_id"), table_name="run_budgets")
    op.drop_table("run_budgets")
    op.drop_index(op.f("ix_coil_parameter_sets_coil_system_id"), table_name="coil_parameter_sets")
    op.drop_table("coil_parameter_sets")
    op.drop_table("budget_templates")
    op.drop_table("sites")
