"""Uncertainty budgets: a template per procedure and the budget of each run, both versioned.

Neither kind of row is ever changed: an edit is a new version, so a result always points at
the exact budget it was solved with.
"""

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, ForeignKey, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column, relationship

from gausslab.auth.models import User
from gausslab.db import Base, UTCDateTime, utcnow


class BudgetTemplate(Base):
    """The rows a procedure's budget starts from (schemas.BudgetRow); the newest version of
    a procedure is the one new runs get."""

    __tablename__ = "budget_templates"
    __table_args__ = (UniqueConstraint("procedure", "version"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    procedure: Mapped[str] = mapped_column(String(40))
    version: Mapped[int]
    name: Mapped[str] = mapped_column(String(200))
    rows: Mapped[list[dict[str, Any]]] = mapped_column(JSON)
    note: Mapped[str] = mapped_column(default="", server_default="")
    created_by_id: Mapped[int | None] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    created_by: Mapped[User | None] = relationship()

    @property
    def created_by_email(self) -> str | None:
        return self.created_by.email if self.created_by is not None else None


class RunBudget(Base):
    """One version of a run's budget: the template's rows with values resolved from the
    run's instruments and site, as edited before solving; the newest version is solved."""

    __tablename__ = "run_budgets"
    __table_args__ = (UniqueConstraint("run_id", "version"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id"), index=True)
    version: Mapped[int]
    template_id: Mapped[int | None] = mapped_column(ForeignKey("budget_templates.id"))
    rows: Mapped[list[dict[str, Any]]] = mapped_column(JSON)
    note: Mapped[str] = mapped_column(default="", server_default="")
    created_by_id: Mapped[int | None] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    template: Mapped[BudgetTemplate | None] = relationship()
    created_by: Mapped[User | None] = relationship()

    @property
    def created_by_email(self) -> str | None:
        return self.created_by.email if self.created_by is not None else None

    @property
    def template_version(self) -> int | None:
        return self.template.version if self.template is not None else None
