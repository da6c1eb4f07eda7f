from datetime import date, datetime
from typing import Any

from sqlalchemy import JSON, Date, ForeignKey, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column, relationship

from gausslab.db import Base, UTCDateTime, utcnow


class CoilSystem(Base):
    __tablename__ = "coil_systems"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    kind: Mapped[str] = mapped_column(String(50))  # helmholtz, braunbek, maxwell, ...
    description: Mapped[str] = mapped_column(default="")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    axes: Mapped[list["CoilAxis"]] = relationship(
        back_populates="coil_system", order_by="CoilAxis.name", cascade="all, delete-orphan"
    )

    def axis(self, name: str) -> "CoilAxis | None":
        return next((a for a in self.axes if a.name == name), None)


class CoilAxis(Base):
    __tablename__ = "coil_axes"
    __table_args__ = (UniqueConstraint("coil_system_id", "name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    coil_system_id: Mapped[int] = mapped_column(ForeignKey("coil_systems.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(String(10))  # X, Y, Z
    orientation: Mapped[str] = mapped_column(String(50))  # e.g. "N-S", "E-W", "vertical"
    approx_constant_nt_per_a: Mapped[float]
    resistance_ohm: Mapped[float]
    max_current_a: Mapped[float]
    # I²R the winding may dissipate, W (None: only the current limit applies)
    max_power_w: Mapped[float | None]

    coil_system: Mapped[CoilSystem] = relationship(back_populates="axes")


class Instrument(Base):
    __tablename__ = "instruments"
    __table_args__ = (UniqueConstraint("make", "model", "serial"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    kind: Mapped[str] = mapped_column(String(50))  # overhauser, current_source, voltmeter, ...
    make: Mapped[str] = mapped_column(String(100))
    model: Mapped[str] = mapped_column(String(100))
    serial: Mapped[str] = mapped_column(String(100))
    # active, sent_for_calibration, out_of_service, retired (schemas.InstrumentStatus)
    status: Mapped[str] = mapped_column(String(30), default="active", server_default="active")
    calibration_interval_days: Mapped[int | None]
    # The due date of the latest calibration; a run may use the instrument up to this day.
    calibration_due: Mapped[date | None] = mapped_column(Date())
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    # Raised by every UPDATE (UPDATE … WHERE version = the one read): a write from a stale
    # copy fails instead of silently overwriting someone else's change.
    version: Mapped[int] = mapped_column(default=1, server_default="1")
    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012 (SQLAlchemy reads it)

    certificates: Mapped[list["InstrumentCertificate"]] = relationship(
        back_populates="instrument",
        order_by=lambda: [InstrumentCertificate.calibration_date.desc(),
                          InstrumentCertificate.id.desc()],
    )

    @property
    def label(self) -> str:
        """How people name it, e.g. ``GEM Systems GSM-19 SIM-19001``."""
        return f"{self.make} {self.model} {self.serial}"


class InstrumentCertificate(Base):
    """A calibration certificate received for one of our instruments (from the issuing lab)."""

    __tablename__ = "instrument_certificates"
    __table_args__ = (UniqueConstraint("issuer", "certificate_number"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    instrument_id: Mapped[int] = mapped_column(ForeignKey("instruments.id"), index=True)
    issuer: Mapped[str] = mapped_column(String(200))
    certificate_number: Mapped[str] = mapped_column(String(100))
    calibration_date: Mapped[date] = mapped_column(Date())
    due_date: Mapped[date] = mapped_column(Date())
    # The calibrated values: [{"quantity", "value", "unit", "expanded_uncertainty",
    # "coverage_factor"}, …]
    values: Mapped[list[dict[str, Any]]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    instrument: Mapped[Instrument] = relationship(back_populates="certificates")
