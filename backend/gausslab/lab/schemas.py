from datetime import UTC, date, datetime
from enum import StrEnum

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


class InstrumentKind(StrEnum):
    overhauser = "overhauser"
    current_source = "current_source"
    voltmeter = "voltmeter"
    shunt = "shunt"
    fluxgate = "fluxgate"


class InstrumentStatus(StrEnum):
    active = "active"
    sent_for_calibration = "sent_for_calibration"
    out_of_service = "out_of_service"
    retired = "retired"


def utc_today() -> date:
    return datetime.now(UTC).date()


class CoilAxisBase(BaseModel):
    name: str = Field(min_length=1, max_length=10, examples=["X"])
    orientation: str = Field(max_length=50, examples=["N-S"])
    approx_constant_nt_per_a: float = Field(gt=0, description="approximate coil constant, nT/A")
    resistance_ohm: float = Field(gt=0)
    max_current_a: float = Field(gt=0, description="maximum current of this axis, A")
    max_power_w: float | None = Field(
        default=None, gt=0, description="power the winding may dissipate (I²R), W; "
        "sequences beyond it are refused"
    )


class CoilAxisRead(CoilAxisBase):
    model_config = ConfigDict(from_attributes=True)
    id: int


class CoilSystemBase(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    kind: str = Field(min_length=1, max_length=50, examples=["helmholtz"])
    description: str = ""


class CoilSystemCreate(CoilSystemBase):
    axes: list[CoilAxisBase] = Field(min_length=1, max_length=3)

    @field_validator("axes")
    @classmethod
    def _unique_axis_names(cls, axes: list[CoilAxisBase]) -> list[CoilAxisBase]:
        names = [a.name for a in axes]
        if len(set(names)) != len(names):
            raise ValueError(f"axis names must be unique, got {names}")
        return axes


class CoilSystemRead(CoilSystemBase):
    model_config = ConfigDict(from_attributes=True)
    id: int
    axes: list[CoilAxisRead]


class InstrumentBase(BaseModel):
    kind: InstrumentKind
    make: str = Field(min_length=1, max_length=100)
    model: str = Field(min_length=1, max_length=100)
    serial: str = Field(min_length=1, max_length=100)
    status: InstrumentStatus = InstrumentStatus.active
    calibration_interval_days: int | None = Field(
        default=None, ge=1, le=3650,
        description="days from a calibration to the next one due; a certificate without a "
        "due date is due this many days after its calibration date",
    )
    calibration_due: date | None = Field(
        default=None, description="a run may use the instrument up to and including this day"
    )


class InstrumentUpdate(BaseModel):
    """The fields a technician may change; only those given are changed. ``version`` is the
    one read: if the instrument changed since, the edit is refused (409), never merged."""

    version: int = Field(ge=1, description="the instrument's version as read")
    status: InstrumentStatus | None = None
    calibration_interval_days: int | None = Field(default=None, ge=1, le=3650)

    @field_validator("status")
    @classmethod
    def _status_not_null(cls, value: InstrumentStatus | None) -> InstrumentStatus:
        if value is None:
            raise ValueError("status cannot be null: give one of "
                             + ", ".join(s.value for s in InstrumentStatus))
        return value


class InstrumentRead(InstrumentBase):
    model_config = ConfigDict(from_attributes=True)
    id: int
    version: int = Field(description="send it back with an edit (PATCH)")


class CertificateValue(BaseModel):
    """One calibrated value of a certificate received, with its expanded uncertainty."""

    quantity: str = Field(min_length=1, max_length=100, examples=["total field offset"])
    value: float = Field(allow_inf_nan=False)
    unit: str = Field(min_length=1, max_length=20, examples=["nT"])
    expanded_uncertainty: float = Field(ge=0, allow_inf_nan=False)
    coverage_factor: float = Field(default=2.0, gt=0, le=10, allow_inf_nan=False)


class InstrumentCertificateCreate(BaseModel):
    issuer: str = Field(min_length=1, max_length=200, examples=["PTB"])
    certificate_number: str = Field(min_length=1, max_length=100)
    calibration_date: date
    due_date: date | None = Field(
        default=None,
        description="next calibration due; default: calibration_date + the instrument's "
        "calibration_interval_days",
    )
    values: list[CertificateValue] = Field(default_factory=list, max_length=200)

    @field_validator("calibration_date")
    @classmethod
    def _not_in_the_future(cls, value: date) -> date:
        if value > (today := utc_today()):
            raise ValueError(f"{value} is in the future (today is {today}, UTC)")
        return value

    @model_validator(mode="after")
    def _due_after_calibration(self) -> "InstrumentCertificateCreate":
        if self.due_date is not None and self.due_date <= self.calibration_date:
            raise ValueError(f"due_date ({self.due_date}) must be after calibration_date "
                             f"({self.calibration_date})")
        return self


class InstrumentCertificateRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    instrument_id: int
    issuer: str
    certificate_number: str
    calibration_date: date
    due_date: date
    values: list[CertificateValue]
    created_at: datetime


class InstrumentDetail(InstrumentRead):
    certificates: list[InstrumentCertificateRead] = Field(description="newest calibration first")
