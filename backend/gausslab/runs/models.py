from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Column,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Table,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column, relationship

from gausslab.auth.models import User
from gausslab.db import Base, UTCDateTime, utcnow
from gausslab.lab.models import CoilAxis, CoilSystem, Instrument, InstrumentCertificate


class RunState(StrEnum):
    draft = "draft"
    queued = "queued"
    running = "running"
    paused = "paused"
    acquired = "acquired"
    solving = "solving"
    solved = "solved"
    submitted = "submitted"  # awaiting review by a second person
    approved = "approved"
    aborted = "aborted"
    failed = "failed"


class Procedure(StrEnum):
    coil_constant = "coil_constant"  # one axis (thesis Table 8)
    orthogonality = "orthogonality"  # a pair of axes (Tables 15-17)
    magnetometer = "magnetometer"  # a tri-axial magnetometer inside the coils (Table 24)
    ambient_survey = "ambient_survey"  # coils at 0 A: the site's noise (SCIENCE §5)


#: The instruments a run used (forward trace: run → standards; reverse: standard → runs).
run_instruments = Table(
    "run_instruments",
    Base.metadata,
    Column("run_id", ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True),
    Column("instrument_id", ForeignKey("instruments.id"), primary_key=True, index=True),
    # The instrument's calibration certificate in force when the run was created
    Column("certificate_id", ForeignKey("instrument_certificates.id"), nullable=True),
)


class Run(Base):
    __tablename__ = "runs"

    id: Mapped[int] = mapped_column(primary_key=True)
    procedure: Mapped[Procedure] = mapped_column(String(40))
    state: Mapped[RunState] = mapped_column(String(20), default=RunState.draft)
    coil_system_id: Mapped[int] = mapped_column(ForeignKey("coil_systems.id"))
    # The axis of a single-axis procedure; the axes of any run are in parameters["axes"].
    axis_id: Mapped[int | None] = mapped_column(ForeignKey("coil_axes.id"))
    operator_id: Mapped[int] = mapped_column(ForeignKey("users.id"))
    station: Mapped[str] = mapped_column(String(100))
    # The validated sequence parameters the run was started with (procedure specific).
    parameters: Mapped[dict[str, Any]] = mapped_column(JSON)
    progress: Mapped[float] = mapped_column(default=0.0)  # 0..1 of the planned steps
    error: Mapped[str | None]
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    # Set by an operator; the station worker stops at its next reading.
    abort_requested_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    # Set by an operator; the station worker pauses at its next reading, cleared to resume.
    pause_requested_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    # Repetitions completed: a resumed or paused run restarts at this repetition.
    checkpoint: Mapped[int] = mapped_column(default=0, server_default="0")
    resumes: Mapped[int] = mapped_column(default=0, server_default="0")  # after a lost worker
    heartbeat_at: Mapped[datetime | None] = mapped_column(UTCDateTime())  # last batch written
    worker: Mapped[str | None] = mapped_column(String(200))  # "host:pid" acquiring it

    coil_system: Mapped[CoilSystem] = relationship()
    axis: Mapped[CoilAxis | None] = relationship()
    operator: Mapped[User] = relationship()
    instruments: Mapped[list[Instrument]] = relationship(
        secondary=run_instruments, order_by=Instrument.id
    )
    # Each instrument's certificate in force when the run was created (run_instruments)
    certificates_in_force: Mapped[list[InstrumentCertificate]] = relationship(
        secondary=run_instruments, order_by=InstrumentCertificate.instrument_id, viewonly=True
    )
    steps: Mapped[list["RunStep"]] = relationship(order_by="RunStep.index")
    events: Mapped[list["RunEvent"]] = relationship(order_by="RunEvent.id", viewonly=True)
    result: Mapped["Result | None"] = relationship(back_populates="run")

    @property
    def axis_name(self) -> str | None:
        return self.axis.name if self.axis is not None else None

    @property
    def axes(self) -> list[str]:
        """The coil axes the run drives."""
        return list(self.parameters.get("axes") or ([self.axis.name] if self.axis else []))

    @property
    def operator_email(self) -> str:
        return self.operator.email

    @property
    def certificate(self):
        return self.result.certificate if self.result else None


class StepStatus(StrEnum):
    recording = "recording"
    complete = "complete"
    # Interrupted (pause, interlock, lost worker) and repeated: kept, never used in a solve.
    abandoned = "abandoned"


class RunStep(Base):
    """One excitation step as it was carried out (the segmentation schedule).

    A step that was repeated keeps its row and samples as ``abandoned`` with the reason in
    ``note``; the repeat is a new row with the next ``index``.
    """

    __tablename__ = "run_steps"
    __table_args__ = (UniqueConstraint("run_id", "index"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    index: Mapped[int]
    repetition: Mapped[int]
    commanded_current_a: Mapped[float | None]  # single-axis procedures
    currents: Mapped[dict[str, float] | None] = mapped_column(JSON)  # A per axis
    started_at: Mapped[datetime] = mapped_column(UTCDateTime())
    ended_at: Mapped[datetime] = mapped_column(UTCDateTime())
    # Acquisition writes "recording" while it samples; imported and older steps are complete.
    status: Mapped[StepStatus] = mapped_column(
        String(20), default=StepStatus.complete, server_default="complete"
    )
    note: Mapped[str | None] = mapped_column(Text)


class RunEvent(Base):
    """Something that happened during acquisition: interlock, pause, resume; append-only."""

    __tablename__ = "run_events"
    __table_args__ = (Index("ix_run_events_run_id_id", "run_id", "id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    time: Mapped[datetime] = mapped_column(UTCDateTime())  # station (UTC) time
    kind: Mapped[str] = mapped_column(String(40))
    message: Mapped[str] = mapped_column(Text)
    step: Mapped[int | None]
    repetition: Mapped[int | None]


class Sample(Base):
    """One raw reading of a time record; never updated or deleted."""

    __tablename__ = "samples"
    __table_args__ = (
        Index("ix_samples_run_id_id", "run_id", "id"),
        Index("ix_samples_run_id_channel_time", "run_id", "channel", "time"),
    )

    # BIGINT on PostgreSQL; SQLite autoincrements only an INTEGER primary key.
    id: Mapped[int] = mapped_column(BigInteger().with_variant(Integer(), "sqlite"), primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    time: Mapped[datetime] = mapped_column(UTCDateTime())
    channel: Mapped[str] = mapped_column(String(40))  # field_nt, current_a, quality
    value: Mapped[float]
    step: Mapped[int | None]

    run: Mapped[Run] = relationship()


class SampleRollup(Base):
    """The M4 summary of a complete channel over fine time buckets (see runs/rollups.py):
    derived from the samples and rebuilt at will, so kept as one packed array."""

    __tablename__ = "sample_rollups"

    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"),
                                        primary_key=True)
    channel: Mapped[str] = mapped_column(String(40), primary_key=True)
    width_us: Mapped[int] = mapped_column(BigInteger)  # fine bucket k: k·width <= t_us < …
    buckets: Mapped[bytes] = mapped_column(LargeBinary)  # rollups.BUCKET records, packed


class Result(Base):
    __tablename__ = "results"

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id"), unique=True)
    quantity: Mapped[str] = mapped_column(String(100))
    unit: Mapped[str] = mapped_column(String(20))
    value: Mapped[float]
    standard_uncertainty: Mapped[float]
    coverage_factor: Mapped[float]
    expanded_uncertainty: Mapped[float]
    # Everything else the solve reported: per-repetition values, exclusions, n, s, method.
    details: Mapped[dict[str, Any]] = mapped_column(JSON)
    software_version: Mapped[str] = mapped_column(String(40))
    # The version of the run's uncertainty budget the result was solved with
    budget_id: Mapped[int | None] = mapped_column(ForeignKey("run_budgets.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    run: Mapped[Run] = relationship(back_populates="result")
    # Issued for this result, oldest first: the first and its amendments
    certificates: Mapped[list["Certificate"]] = relationship(  # noqa: F821 (certificates)
        back_populates="result", viewonly=True, order_by="Certificate.id"
    )

    @property
    def certificate(self):
        """The certificate in force: the newest of the chain of amendments, or None."""
        return self.certificates[-1] if self.certificates else None
