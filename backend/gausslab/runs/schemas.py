from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    ModelWrapValidatorHandler,
    Tag,
    field_validator,
    model_validator,
)

from gausslab.certificates.schemas import CertificateRead
from gausslab.lab.schemas import CertificateInForce, RunInstrumentRead
from gausslab.runs.models import Procedure, RunState, StepStatus


class InterlockSettings(BaseModel):
    """When acquisition holds and repeats a step, or stops."""

    min_quality: int = Field(default=50, ge=0, le=99,
                             description="lowest acceptable magnetometer quality number")
    disturbance_nt: float = Field(
        default=20.0, gt=0,
        description="largest spread of a step's readings after its dead band, nT; more is an "
        "ambient disturbance: hold, then repeat the step",
    )
    current_tolerance: float = Field(
        default=0.01, gt=0, le=0.5,
        description="allowed |measured − commanded| current as a fraction of the commanded "
        "current (plus 1 mA); beyond it, or beyond the axis limit, the run stops",
    )
    max_repeats: int = Field(default=3, ge=0, le=20,
                             description="repeats of one step before the run fails")
    hold_s: float = Field(default=20.0, ge=0, le=3600,
                          description="station seconds to hold before repeating a step")


class SequenceTiming(BaseModel):
    """What every procedure's sequence shares: step timing and interlocks."""

    coil_system_id: int
    dwell_s: float = Field(default=20.0, ge=5.0, le=3600.0, description="duration of each step")
    dead_band_s: float = Field(default=3.0, ge=0.0, description="settling time dropped after a switch")
    interlocks: InterlockSettings = Field(default_factory=InterlockSettings)
    instrument_ids: list[int] = Field(
        default_factory=list, max_length=50,
        description="the instruments the run uses; each must be active and in calibration",
    )

    @model_validator(mode="after")
    def _dead_band_inside_dwell(self) -> "SequenceTiming":
        if self.dead_band_s >= self.dwell_s:
            raise ValueError(
                f"dead_band_s ({self.dead_band_s} s) must be shorter than dwell_s "
                f"({self.dwell_s} s), or no reading of a step would be used"
            )
        return self


AxisName = Annotated[str, Field(min_length=1, max_length=10, examples=["X"])]


class CoilConstantRunCreate(SequenceTiming):
    """A coil-constant sequence (thesis Table 8): zero, +I, −I steps, repeated."""

    procedure: Literal[Procedure.coil_constant] = Procedure.coil_constant
    axis: AxisName
    current_a: float = Field(gt=0, description="magnitude of the +I and −I steps, A")
    repetitions: int = Field(default=20, ge=2, le=500)
    drift_limit_nt: float | None = Field(
        default=20.0, gt=0,
        description="exclude a repetition whose ambient field, read in the zero steps around "
        "it, varies by more than this (nT); null: keep every repetition",
    )


class OrthogonalityRunCreate(SequenceTiming):
    """The angle between two axes (thesis Tables 15–17): current combinations of both axes,
    each sequence followed by a zero step. Give ``current_a`` (magnitudes for the four
    polarity combinations) or ``combinations_a`` (the thesis's own lists)."""

    procedure: Literal[Procedure.orthogonality]
    axes: tuple[AxisName, AxisName] = Field(examples=[["X", "Y"]])
    current_a: tuple[float, float] | None = Field(
        default=None, description="magnitudes (A) of the two axes' currents, all polarities"
    )
    combinations_a: list[tuple[float, float]] | None = Field(
        default=None, min_length=3, max_length=20,
        description="explicit (I_a, I_b) combinations in A, at least three",
    )
    repetitions: int = Field(default=10, ge=1, le=200)
    dwell_s: float = Field(default=50.0, ge=5.0, le=3600.0, description="thesis: 50 s per step")

    @model_validator(mode="after")
    def _one_way_of_giving_currents(self) -> "OrthogonalityRunCreate":
        if (self.current_a is None) == (self.combinations_a is None):
            raise ValueError("give either current_a (two magnitudes) or combinations_a")
        if self.axes[0] == self.axes[1]:
            raise ValueError(f"axes: two different axes are needed, got {list(self.axes)}")
        if self.current_a is not None and min(self.current_a) <= 0:
            raise ValueError("current_a: both magnitudes must be greater than 0 A")
        return self


class MagnetometerRunCreate(SequenceTiming):
    """A tri-axial magnetometer inside the coil system (thesis Table 24): seven field vectors
    of ±``field_ut`` per axis, a zero step after each sequence; no field nulling."""

    procedure: Literal[Procedure.magnetometer]
    field_ut: float = Field(default=25.0, gt=0, le=60.0, description="applied field per axis, µT")
    repetitions: int = Field(default=12, ge=1, le=200,
                             description="the thesis takes type A from ≥ 12 sequences")


class AmbientSurveyRunCreate(SequenceTiming):
    """The site's ambient field with the coils at 0 A: the noise survey before a
    calibration (SCIENCE §5; peak-to-peak in windows of ``dwell_s``)."""

    procedure: Literal[Procedure.ambient_survey]
    dwell_s: float = Field(default=300.0, ge=60.0, le=3600.0, description="window length, s")
    repetitions: int = Field(default=12, ge=1, le=2000, description="number of windows")


def _procedure_of(body: Any) -> str:
    """Older clients send no procedure: they mean a coil constant."""
    value = body.get("procedure") if isinstance(body, dict) else getattr(body, "procedure", None)
    return str(value or Procedure.coil_constant)


RunCreate = Annotated[
    Annotated[CoilConstantRunCreate, Tag(Procedure.coil_constant)]
    | Annotated[OrthogonalityRunCreate, Tag(Procedure.orthogonality)]
    | Annotated[MagnetometerRunCreate, Tag(Procedure.magnetometer)]
    | Annotated[AmbientSurveyRunCreate, Tag(Procedure.ambient_survey)],
    Discriminator(_procedure_of),
]


class RunStepRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    index: int
    repetition: int
    commanded_current_a: float | None = Field(description="single-axis procedures")
    currents: dict[str, float] | None = Field(description="commanded current per axis, A")
    started_at: datetime
    ended_at: datetime
    status: StepStatus
    note: str | None


class RunEventRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    time: datetime = Field(description="station time (UTC)")
    kind: str = Field(examples=["ambient_disturbance", "magnetometer_quality", "paused",
                                "resumed", "worker_lost"])
    message: str
    step: int | None
    repetition: int | None


class ResultRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    quantity: str
    unit: str
    value: float
    standard_uncertainty: float
    coverage_factor: float
    expanded_uncertainty: float
    details: dict[str, Any]
    software_version: str
    budget_id: int | None = Field(
        default=None, description="the version of the run's uncertainty budget it was solved "
        "with (GET /runs/{id}/budget/versions); null: solved without one")
    created_at: datetime


class RunRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    procedure: Procedure
    state: RunState
    coil_system_id: int
    axis_id: int | None
    axis_name: str | None
    axes: list[str]
    operator_email: str
    station: str
    parameters: dict[str, Any]
    progress: float
    error: str | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    abort_requested_at: datetime | None
    pause_requested_at: datetime | None
    checkpoint: int = Field(description="repetitions completed")
    resumes: int = Field(description="times the run was resumed after losing its worker")
    heartbeat_at: datetime | None = Field(description="last batch written by the station")
    worker: str | None = Field(description="host:pid of the process that acquired it last")
    result: ResultRead | None
    certificate: CertificateRead | None
    instruments: list[RunInstrumentRead] = Field(
        description="the instruments the run used, each with its certificate in force then")

    @model_validator(mode="wrap")
    @classmethod
    def _certificates_in_force(cls, data: Any,
                               handler: ModelWrapValidatorHandler["RunRead"]) -> "RunRead":
        """From a Run: each instrument's certificate in force (run_instruments)."""
        read = handler(data)
        if (certificates := getattr(data, "certificates_in_force", None)) is not None:
            by_instrument = {c.instrument_id: c for c in certificates}
            for instrument in read.instruments:
                if (certificate := by_instrument.get(instrument.id)) is not None:
                    instrument.certificate_in_force = CertificateInForce.model_validate(
                        certificate)
        return read


class SampleRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    time: datetime
    channel: str
    value: float
    step: int | None


class SamplePage(BaseModel):
    items: list[SampleRead]
    next_after_id: int = Field(description="pass as after_id to get the samples that follow")


class RecordImportForm(BaseModel):
    """The form fields of a time-record import (the files come alongside)."""

    procedure: Literal[Procedure.coil_constant] = Procedure.coil_constant
    coil_system_id: int
    axis: str = Field(min_length=1, max_length=10, examples=["X"])
    instrument_ids: list[int] = Field(
        default_factory=list, max_length=20,
        description="the instruments the record was measured with (its budget comes from "
        "their specifications and certificates); each must have had a calibration "
        "certificate in force over the record's dates")
    current_a: float = Field(gt=0, allow_inf_nan=False,
                             description="magnitude of the +I and −I steps, A")
    dead_band_s: float = Field(
        default=3.0, ge=0.0, allow_inf_nan=False,
        description="settling time dropped after each detected switch, s"
    )
    drift_limit_nt: float | None = Field(
        default=20.0, gt=0, allow_inf_nan=False,
        description="exclude a repetition whose ambient field varies by more than this (nT); "
        "empty: keep every repetition",
    )
    max_gap_s: float = Field(
        default=1.0, ge=0.0, allow_inf_nan=False,
        description="separate logs: largest time difference to the nearest reading merged "
        "onto a magnetometer reading, s",
    )
    shunt_ohm: float | None = Field(
        default=None, gt=0, allow_inf_nan=False,
        description="shunt resistance, Ω, for current_a = voltage_v / R"
    )
    level_tolerance_a: float | None = Field(
        default=None, gt=0, allow_inf_nan=False,
        description="a reading belongs to a level (0, +I, −I) within this many A; "
        "default 10 % of current_a",
    )
    min_step_samples: int = Field(
        default=3, ge=1, description="fewest readings at one level that make a step"
    )

    @field_validator("drift_limit_nt", "shunt_ohm", "level_tolerance_a", mode="before")
    @classmethod
    def _empty_is_none(cls, value: Any) -> Any:
        return None if value == "" else value


class ChannelRecordRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    channel: str
    n_samples: int = Field(description="stored samples of the channel in the range")
    decimated: bool = Field(
        description="true: each time bucket kept its first, lowest, highest and last sample"
    )
    time: list[datetime]
    value: list[float]


class RecordRead(BaseModel):
    """A run's time record for plotting: at most max_points points per channel."""

    model_config = ConfigDict(from_attributes=True)
    run_id: int
    start: datetime | None
    end: datetime | None
    max_points: int
    buckets: int = Field(description="equal time buckets between start and end (decimation)")
    bucket_width_us: int = Field(
        description="bucket k holds start + k·width <= time < start + (k+1)·width, µs"
    )
    channels: list[ChannelRecordRead]
