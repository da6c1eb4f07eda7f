from datetime import date, datetime
from typing import Any

from sqlalchemy import JSON, Date, ForeignKey, LargeBinary, String, UniqueConstraint
from sqlalchemy.orm import Mapped, deferred, mapped_column, relationship

from gausslab.auth.models import User
from gausslab.db import Base, UTCDateTime, utcnow


class Site(Base):
    """Where coil systems stand: the place and its ambient field, surveyed over time."""

    __tablename__ = "sites"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    location: Mapped[str] = mapped_column(String(300), default="", server_default="")
    latitude_deg: Mapped[float | None]
    longitude_deg: Mapped[float | None]
    elevation_m: Mapped[float | None]
    description: Mapped[str] = mapped_column(default="", server_default="")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    version: Mapped[int] = mapped_column(default=1, server_default="1")
    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012 (SQLAlchemy reads it)

    surveys: Mapped[list["SiteSurvey"]] = relationship(
        back_populates="site",
        order_by=lambda: [SiteSurvey.measured_at.desc(), SiteSurvey.id.desc()],
    )

    @property
    def ambient(self) -> dict[str, Any] | None:
        """The newest known value of each surveyed quantity (each may come from a different
        survey) and ``measured_at``, the newest of those surveys; None without surveys."""
        values: dict[str, Any] = {}
        times = []
        for survey in self.surveys:  # newest first
            for name in SURVEY_QUANTITIES:
                if name not in values and getattr(survey, name) is not None:
                    values[name] = getattr(survey, name)
                    times.append(survey.measured_at)
        if not values:
            return None
        return {name: values.get(name) for name in SURVEY_QUANTITIES} | {
            "measured_at": max(times)}


#: the quantities a survey may carry
SURVEY_QUANTITIES = ("magnitude_nt", "inclination_deg", "declination_deg",
                     "noise_peak_to_peak_nt")


class SiteSurvey(Base):
    """The ambient field at a site at one time: entered (e.g. from an observatory) or from an
    ambient-survey run. Rows are history, never changed; the newest one is in force."""

    __tablename__ = "site_surveys"

    id: Mapped[int] = mapped_column(primary_key=True)
    site_id: Mapped[int] = mapped_column(ForeignKey("sites.id"), index=True)
    measured_at: Mapped[datetime] = mapped_column(UTCDateTime())
    magnitude_nt: Mapped[float | None]  # total field |B_E|
    inclination_deg: Mapped[float | None]  # I, positive downwards
    declination_deg: Mapped[float | None]  # D, positive east of north
    # Largest 5-minute peak-to-peak of the ambient field (SCIENCE §5), nT
    noise_peak_to_peak_nt: Mapped[float | None]
    source: Mapped[str] = mapped_column(String(20))  # entered, run
    run_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id"))
    note: Mapped[str] = mapped_column(default="", server_default="")
    created_by_id: Mapped[int | None] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    site: Mapped[Site] = relationship(back_populates="surveys")


class CoilSystem(Base):
    __tablename__ = "coil_systems"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    # helmholtz, square_helmholtz, braunbek, maxwell, lee_whiting, merritt_3, … (schemas)
    kind: Mapped[str] = mapped_column(String(50))
    description: Mapped[str] = mapped_column(default="")
    # The winding geometry the homogeneity map is computed from, e.g. {"radius_m", "turns"}
    geometry: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    site_id: Mapped[int | None] = mapped_column(ForeignKey("sites.id"), index=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    version: Mapped[int] = mapped_column(default=1, server_default="1")
    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012 (SQLAlchemy reads it)

    site: Mapped[Site | None] = relationship()
    axes: Mapped[list["CoilAxis"]] = relationship(
        back_populates="coil_system", order_by="CoilAxis.name", cascade="all, delete-orphan"
    )
    parameter_sets: Mapped[list["CoilParameterSet"]] = relationship(
        back_populates="coil_system", order_by="CoilParameterSet.version", viewonly=True
    )

    @property
    def site_name(self) -> str | None:
        return self.site.name if self.site is not None else None

    def axis(self, name: str) -> "CoilAxis | None":
        return next((a for a in self.axes if a.name == name), None)

    @property
    def current_parameters(self) -> "CoilParameterSet | None":
        """The calibrated parameters in force: the newest version."""
        return self.parameter_sets[-1] if self.parameter_sets else None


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
    inductance_h: Mapped[float | None]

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
    # How the station reaches it, e.g. {"port": "/dev/ttyUSB0", "baudrate": 9600} or
    # {"url": "socket://10.0.0.5:502", "device_id": 1}
    connection: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    # The manufacturer's accuracy specification as data (schemas.AccuracyTerm): a list of
    # terms such as ppm of reading, ppm of range, an absolute bound; budgets derive from it
    accuracy: Mapped[list[dict[str, Any]] | None] = mapped_column(JSON)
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
    # The certificate document as received (PDF or XML), with its hash; loaded on demand
    file_name: Mapped[str | None] = mapped_column(String(255))
    file_media_type: Mapped[str | None] = mapped_column(String(100))
    file_sha256: Mapped[str | None] = mapped_column(String(64))
    file_content: Mapped[bytes | None] = deferred(mapped_column(LargeBinary()))

    instrument: Mapped[Instrument] = relationship(back_populates="certificates")


class CoilParameterSet(Base):
    """One calibrated version of a coil system's parameters; never changed (the next
    calibration is the next version). The newest version is the one in force."""

    __tablename__ = "coil_parameter_sets"
    __table_args__ = (UniqueConstraint("coil_system_id", "version"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    coil_system_id: Mapped[int] = mapped_column(ForeignKey("coil_systems.id"), index=True)
    version: Mapped[int]
    # {"X": {"value": 46498.06, "standard_uncertainty": 0.35}, …} in nT/A
    constants: Mapped[dict[str, Any]] = mapped_column(JSON)
    # {"XY": {"value": 89.988, "standard_uncertainty": 0.0012}, …} in degrees
    angles: Mapped[dict[str, Any]] = mapped_column(JSON)
    # {"parameters": ["S_X", …, "alpha_XY", …], "matrix": [[…]]} in those units, or None
    covariance: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    source_run_ids: Mapped[list[int]] = mapped_column(JSON)
    approved_by_id: Mapped[int | None] = mapped_column(ForeignKey("users.id"))
    approved_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    note: Mapped[str] = mapped_column(default="", server_default="")

    coil_system: Mapped[CoilSystem] = relationship(back_populates="parameter_sets")
    approved_by: Mapped[User | None] = relationship()

    @property
    def approved_by_email(self) -> str | None:
        return self.approved_by.email if self.approved_by is not None else None
