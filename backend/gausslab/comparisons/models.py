"""Inter-laboratory comparisons: our result and other laboratories' for the same measurands."""

from datetime import datetime

from sqlalchemy import ForeignKey, String
from sqlalchemy.orm import Mapped, mapped_column, relationship

from gausslab.auth.models import User
from gausslab.db import Base, UTCDateTime, utcnow


class Comparison(Base):
    __tablename__ = "comparisons"

    id: Mapped[int] = mapped_column(primary_key=True)
    title: Mapped[str] = mapped_column(String(200), unique=True)
    quantity: Mapped[str] = mapped_column(String(100))  # e.g. "coil constant"
    unit: Mapped[str] = mapped_column(String(20))
    description: Mapped[str] = mapped_column(default="", server_default="")
    created_by_id: Mapped[int | None] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    created_by: Mapped[User | None] = relationship()
    entries: Mapped[list["ComparisonEntry"]] = relationship(
        back_populates="comparison", order_by="ComparisonEntry.id"
    )


class ComparisonEntry(Base):
    """One laboratory's value of one measurand (e.g. axis X), with U and k as it reported
    them; the reference entry of a measurand is the one the others are compared with."""

    __tablename__ = "comparison_entries"

    id: Mapped[int] = mapped_column(primary_key=True)
    comparison_id: Mapped[int] = mapped_column(ForeignKey("comparisons.id"), index=True)
    measurand: Mapped[str] = mapped_column(String(100))  # e.g. "X (N-S)"
    laboratory: Mapped[str] = mapped_column(String(200))
    method: Mapped[str] = mapped_column(String(300))
    value: Mapped[float]
    expanded_uncertainty: Mapped[float]
    coverage_factor: Mapped[float]
    is_reference: Mapped[bool] = mapped_column(default=False)
    run_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id"))  # ours, when it is
    note: Mapped[str] = mapped_column(default="", server_default="")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    comparison: Mapped[Comparison] = relationship(back_populates="entries")
