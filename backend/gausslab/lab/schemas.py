from datetime import UTC, date, datetime, timedelta
from enum import StrEnum
from typing import Annotated, Any, Literal
from urllib.parse import urlsplit

import numpy as np
from pydantic import (
    AwareDatetime,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    computed_field,
    field_validator,
    model_validator,
)

from gausslab.lab.accuracy import AccuracyTerm
from gausslab.lab.models import SURVEY_QUANTITIES


class InstrumentKind(StrEnum):
    overhauser = "overhauser"
    current_source = "current_source"
    voltmeter = "voltmeter"
    shunt = "shunt"
    fluxgate = "fluxgate"
    imu = "imu"


class InstrumentStatus(StrEnum):
    active = "active"
    sent_for_calibration = "sent_for_calibration"
    out_of_service = "out_of_service"
    retired = "retired"


def utc_today() -> date:
    return datetime.now(UTC).date()


#: An active instrument due within this many days (inclusive) is ``due_soon``.
DUE_SOON_DAYS = 30


class CalibrationState(StrEnum):
    in_calibration = "in_calibration"
    due_soon = "due_soon"  # due within DUE_SOON_DAYS days, today included
    overdue = "overdue"  # the due date has passed: a run refuses it
    no_due_date = "no_due_date"
    not_active = "not_active"  # sent for calibration, out of service or retired


def calibration_state_of(status: str, calibration_due: date | None, *,
                         today: date) -> CalibrationState:
    """The one definition of the states (lab.service.calibration_state_condition says the
    same in SQL, for the list filter)."""
    if status != InstrumentStatus.active:
        return CalibrationState.not_active
    if calibration_due is None:
        return CalibrationState.no_due_date
    if calibration_due < today:
        return CalibrationState.overdue
    if (calibration_due - today).days <= DUE_SOON_DAYS:
        return CalibrationState.due_soon
    return CalibrationState.in_calibration


class SerialConnection(BaseModel):
    """A serial port of the station PC (or a pty of the virtual lab)."""

    model_config = ConfigDict(extra="forbid")
    port: str = Field(min_length=1, max_length=200, examples=["/dev/ttyUSB0", "COM3"])
    baudrate: int = Field(default=9600, ge=1, le=10_000_000)
    bytesize: Literal[5, 6, 7, 8] = 8
    parity: Literal["N", "E", "O"] = Field(default="N", description="none, even, odd")
    stopbits: Literal[1, 2] = 1
    timeout_s: float = Field(default=1.0, gt=0, le=600, allow_inf_nan=False,
                             description="how long to wait for an answer, s")


#: The URL schemes the station's transports open (hardware/transport.py, the Modbus driver)
CONNECTION_SCHEMES = ("socket", "rfc2217", "modbus-tcp")


class UrlConnection(BaseModel):
    """An instrument on the network: a serial server (socket://, rfc2217://) or Modbus TCP."""

    model_config = ConfigDict(extra="forbid")
    url: str = Field(min_length=1, max_length=300,
                     examples=["socket://10.0.0.5:4001", "modbus-tcp://10.0.0.7:502"])
    device_id: int | None = Field(default=None, ge=0, le=255,
                                  description="Modbus unit id (slave address)")

    @field_validator("url")
    @classmethod
    def _scheme_host_and_port(cls, url: str) -> str:
        url = url.strip()
        parts = urlsplit(url)
        if parts.scheme not in CONNECTION_SCHEMES or not url.startswith(f"{parts.scheme}://"):
            schemes = ", ".join(f"{s}://" for s in CONNECTION_SCHEMES)
            raise ValueError(f"{url!r} must start with one of {schemes}")
        try:
            port = parts.port
        except ValueError:  # not a number, or out of range
            port = None
        if not parts.hostname or not port:
            raise ValueError(f"{url!r} must name a host and a port 1-65535, e.g. "
                             f"{parts.scheme}://10.0.0.5:502")
        return url


def _connection_shape(value: Any) -> str:
    if isinstance(value, dict):
        return "url" if "url" in value else "serial"
    return "url" if isinstance(value, UrlConnection) else "serial"


#: How the station reaches an instrument: a serial port, or a URL
InstrumentConnection = Annotated[
    Annotated[SerialConnection, Tag("serial")] | Annotated[UrlConnection, Tag("url")],
    Discriminator(_connection_shape),
]


class CoilSystemKind(StrEnum):
    """The winding design (the constructors of gausslab.science.homogeneity)."""

    helmholtz = "helmholtz"  # circular
    square_helmholtz = "square_helmholtz"
    braunbek = "braunbek"
    maxwell = "maxwell"
    lee_whiting = "lee_whiting"
    merritt_3 = "merritt_3"
    merritt_4 = "merritt_4"
    alldred_scollar = "alldred_scollar"
    rubens = "rubens"
    custom = "custom"


#: kinds wound on circles (geometry ``radius_m``) and on squares (geometry ``side_m``)
CIRCULAR_KINDS = frozenset({CoilSystemKind.helmholtz, CoilSystemKind.braunbek,
                            CoilSystemKind.maxwell, CoilSystemKind.lee_whiting})
SQUARE_KINDS = frozenset({CoilSystemKind.square_helmholtz, CoilSystemKind.merritt_3,
                          CoilSystemKind.merritt_4, CoilSystemKind.alldred_scollar,
                          CoilSystemKind.rubens})


class CoilGeometry(BaseModel):
    """The winding's size: ``radius_m`` for a circular kind (the radius the science
    constructor takes, e.g. the larger, inner pair of a Braunbek system), ``side_m`` for a
    square kind; ``turns`` per coil (the kind's standard ampere-turn ratios apply)."""

    model_config = ConfigDict(extra="forbid")
    radius_m: float | None = Field(default=None, gt=0, le=50, allow_inf_nan=False)
    side_m: float | None = Field(default=None, gt=0, le=100, allow_inf_nan=False)
    turns: float | None = Field(default=None, gt=0, le=1e6, allow_inf_nan=False)


def check_geometry(kind: CoilSystemKind, geometry: CoilGeometry | None) -> None:
    """Raise ValueError when ``geometry`` does not fit ``kind`` (None always fits, except
    that a custom system has no standard geometry at all)."""
    if geometry is None:
        return
    if kind == CoilSystemKind.custom:
        raise ValueError("a custom coil system has no standard geometry: give null")
    size, other = ("radius_m", "side_m") if kind in CIRCULAR_KINDS else ("side_m", "radius_m")
    shape = "circular" if kind in CIRCULAR_KINDS else "square"
    if getattr(geometry, other) is not None:
        raise ValueError(f"{kind.value} is {shape}: give {size}, not {other}")
    if getattr(geometry, size) is None:
        raise ValueError(f"{kind.value} is {shape}: {size} is required")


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
    inductance_h: float | None = Field(default=None, gt=0, allow_inf_nan=False,
                                       description="inductance of the winding, H")


class CoilAxisRead(CoilAxisBase):
    model_config = ConfigDict(from_attributes=True)
    id: int


class CoilSystemBase(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    kind: CoilSystemKind = Field(examples=["helmholtz"])
    description: str = ""
    geometry: CoilGeometry | None = Field(
        default=None, description="radius_m (circular kinds) or side_m (square kinds), "
        "optional turns; null: no homogeneity map")
    site_id: int | None = Field(default=None, description="the site the system stands at")


class CoilSystemCreate(CoilSystemBase):
    axes: list[CoilAxisBase] = Field(min_length=1, max_length=3)

    @field_validator("axes")
    @classmethod
    def _unique_axis_names(cls, axes: list[CoilAxisBase]) -> list[CoilAxisBase]:
        names = [a.name for a in axes]
        if len(set(names)) != len(names):
            raise ValueError(f"axis names must be unique, got {names}")
        return axes

    @model_validator(mode="after")
    def _geometry_fits_kind(self) -> "CoilSystemCreate":
        try:
            check_geometry(self.kind, self.geometry)
        except ValueError as exc:
            raise ValueError(f"geometry: {exc}") from None
        return self


class CoilSystemUpdate(BaseModel):
    """The fields that may change; only those given are changed. ``version`` is the one
    read: if the system changed since, the edit is refused (409), never merged."""

    model_config = ConfigDict(extra="forbid")
    version: int = Field(ge=1, description="the coil system's version as read")
    name: str | None = Field(default=None, min_length=1, max_length=200)
    description: str | None = None
    site_id: int | None = Field(default=None, description="null: not at any site")
    geometry: CoilGeometry | None = None

    @field_validator("name", "description")
    @classmethod
    def _not_null(cls, value: str | None, info) -> str:
        if value is None:
            raise ValueError(f"{info.field_name} cannot be null")
        return value


class ParameterValue(BaseModel):
    """A calibrated value and its standard uncertainty."""

    value: float = Field(allow_inf_nan=False)
    standard_uncertainty: float = Field(allow_inf_nan=False)


class ConstantValue(ParameterValue):
    """A coil constant in nT/A with its standard uncertainty."""

    value: float = Field(gt=0, allow_inf_nan=False, description="nT/A")
    standard_uncertainty: float = Field(gt=0, allow_inf_nan=False, description="nT/A")


class AngleValue(ParameterValue):
    """The angle between two coil axes in degrees with its standard uncertainty."""

    value: float = Field(gt=0, lt=180, allow_inf_nan=False, description="degrees")
    standard_uncertainty: float = Field(gt=0, allow_inf_nan=False, description="degrees")


class Covariance(BaseModel):
    """The covariance of the parameters named (``S_<axis>`` in nT/A, ``alpha_<pair>`` in
    degrees), e.g. from a joint fit: square, symmetric, positive semi-definite."""

    parameters: list[str] = Field(min_length=1, max_length=12, examples=[["S_X", "alpha_XY"]])
    matrix: list[list[float]] = Field(min_length=1, max_length=12)

    @model_validator(mode="after")
    def _a_covariance(self) -> "Covariance":
        n = len(self.parameters)
        if len(set(self.parameters)) != n:
            raise ValueError(f"parameters must be unique, got {self.parameters}")
        if len(self.matrix) != n or any(len(row) != n for row in self.matrix):
            shape = f"{len(self.matrix)}×{'/'.join(str(len(r)) for r in self.matrix)}"
            raise ValueError(f"matrix must be square {n}×{n} (one row and column per "
                             f"parameter), got {shape}")
        m = np.asarray(self.matrix, dtype=float)
        if not np.all(np.isfinite(m)):
            raise ValueError("matrix must be finite")
        scale = float(np.max(np.abs(m))) or 1.0
        if not np.allclose(m, m.T, rtol=0, atol=1e-9 * scale):
            i, j = np.unravel_index(np.argmax(np.abs(m - m.T)), m.shape)
            raise ValueError(f"matrix is not symmetric: [{i}][{j}] = {m[i, j]:g} but "
                             f"[{j}][{i}] = {m[j, i]:g}")
        smallest = float(np.linalg.eigvalsh(m).min())
        if smallest < -1e-9 * scale:
            raise ValueError(f"matrix is not positive semi-definite (smallest eigenvalue "
                             f"{smallest:g})")
        return self


class ParameterSetCreate(BaseModel):
    """A new version of a coil system's calibrated parameters. Constants and angles not
    given are carried forward from the version in force."""

    constants: dict[str, ConstantValue] = Field(
        default_factory=dict, description="per axis name, nT/A",
        examples=[{"X": {"value": 46498.06, "standard_uncertainty": 0.35}}])
    angles: dict[str, AngleValue] = Field(
        default_factory=dict, description="per axis pair (e.g. XY), degrees",
        examples=[{"XY": {"value": 89.988, "standard_uncertainty": 0.0012}}])
    covariance: Covariance | None = None
    source_run_ids: list[int] = Field(default_factory=list, max_length=50)
    note: str = Field(default="", max_length=2000)


class ParameterSetFromRuns(BaseModel):
    """A new version from solved runs of the coil system: a coil-constant run sets its
    axis's constant, an orthogonality run its pair's angle; the rest is carried forward."""

    run_ids: list[int] = Field(min_length=1, max_length=50)
    note: str = Field(default="", max_length=2000)


class ParameterSetRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    coil_system_id: int
    version: int
    constants: dict[str, ParameterValue] = Field(description="per axis, nT/A")
    angles: dict[str, ParameterValue] = Field(description="per axis pair, degrees")
    covariance: Covariance | None
    source_run_ids: list[int]
    approved_by_email: str | None
    approved_at: datetime
    note: str


class CoilSystemRead(CoilSystemBase):
    model_config = ConfigDict(from_attributes=True)
    id: int
    axes: list[CoilAxisRead]
    site_name: str | None
    version: int = Field(description="send it back with an edit (PATCH)")
    current_parameters: ParameterSetRead | None = Field(
        description="the calibrated parameters in force: the newest version")


class MapPlane(StrEnum):
    xy = "xy"
    xz = "xz"
    yz = "yz"


class HomogeneityMap(BaseModel):
    """The relative deviation of one axis's field component (along that axis) from its
    value at the centre, in a plane through the centre of the coil frame."""

    plane: MapPlane
    axis: str = Field(description="the coil axis whose field component is mapped")
    x_m: list[float] = Field(description="first coordinate of the plane, m")
    y_m: list[float] = Field(description="second coordinate of the plane, m")
    relative_deviation_ppm: list[list[float | None]] = Field(
        description="(B(r) − B(0))/B(0) of the component along the axis, ppm; one row per "
        "y_m value; null on a conductor")
    homogeneous_radius_m: float = Field(
        description="radius of the largest centred sphere within homogeneous_tolerance_ppm "
        "(vector deviation |B − B(0)|/|B(0)|)")
    homogeneous_tolerance_ppm: float


# --- sites -------------------------------------------------------------------------------
class SiteBase(BaseModel):
    name: str = Field(min_length=1, max_length=200, examples=["PTB Braunschweig, Braunbek hall"])
    location: str = Field(default="", max_length=300)
    latitude_deg: float | None = Field(default=None, ge=-90, le=90, allow_inf_nan=False)
    longitude_deg: float | None = Field(default=None, ge=-180, le=180, allow_inf_nan=False)
    elevation_m: float | None = Field(default=None, ge=-500, le=9000, allow_inf_nan=False)
    description: str = ""


class SiteCreate(SiteBase):
    pass


class SiteUpdate(BaseModel):
    """The fields that may change; only those given are changed (coordinates may be set to
    null). ``version`` is the one read: a stale edit is refused (409)."""

    model_config = ConfigDict(extra="forbid")
    version: int = Field(ge=1, description="the site's version as read")
    name: str | None = Field(default=None, min_length=1, max_length=200)
    location: str | None = Field(default=None, max_length=300)
    latitude_deg: float | None = Field(default=None, ge=-90, le=90, allow_inf_nan=False)
    longitude_deg: float | None = Field(default=None, ge=-180, le=180, allow_inf_nan=False)
    elevation_m: float | None = Field(default=None, ge=-500, le=9000, allow_inf_nan=False)
    description: str | None = None

    @field_validator("name", "location", "description")
    @classmethod
    def _not_null(cls, value: str | None, info) -> str:
        if value is None:
            raise ValueError(f"{info.field_name} cannot be null")
        return value


#: a measured_at may be this far ahead of the server's clock (clocks differ a little)
CLOCK_SLACK = timedelta(minutes=1)


class SiteSurveyBase(BaseModel):
    magnitude_nt: float | None = Field(default=None, gt=0, le=200_000, allow_inf_nan=False,
                                       description="total field |B_E|, nT")
    inclination_deg: float | None = Field(default=None, ge=-90, le=90, allow_inf_nan=False,
                                          description="I, positive downwards")
    declination_deg: float | None = Field(default=None, ge=-180, le=180, allow_inf_nan=False,
                                          description="D, positive east of north")
    noise_peak_to_peak_nt: float | None = Field(
        default=None, ge=0, allow_inf_nan=False,
        description="largest 5-minute peak-to-peak of the ambient field, nT")


class SiteSurveyCreate(SiteSurveyBase):
    """The ambient field at the site at one time (e.g. from an observatory or a survey):
    at least one quantity."""

    measured_at: AwareDatetime = Field(description="with a UTC offset, not in the future")
    note: str = Field(default="", max_length=2000)

    @field_validator("measured_at")
    @classmethod
    def _not_in_the_future(cls, value: datetime) -> datetime:
        if value > (now := datetime.now(UTC)) + CLOCK_SLACK:
            raise ValueError(f"{value.isoformat()} is in the future (now is "
                             f"{now.isoformat(timespec='seconds')})")
        return value.astimezone(UTC)

    @model_validator(mode="after")
    def _a_quantity(self) -> "SiteSurveyCreate":
        if all(getattr(self, name) is None for name in SURVEY_QUANTITIES):
            raise ValueError("give at least one of " + ", ".join(SURVEY_QUANTITIES))
        return self


class SurveySource(StrEnum):
    entered = "entered"
    run = "run"


class SiteSurveyRead(SiteSurveyBase):
    model_config = ConfigDict(from_attributes=True)
    id: int
    site_id: int
    measured_at: datetime
    source: SurveySource
    run_id: int | None
    note: str
    created_at: datetime


class SiteAmbient(SiteSurveyBase):
    """The newest known value of each quantity (each may come from a different survey)."""

    measured_at: datetime = Field(description="the newest of the surveys the values come from")


class SiteRead(SiteBase):
    model_config = ConfigDict(from_attributes=True)
    id: int
    version: int = Field(description="send it back with an edit (PATCH)")
    created_at: datetime
    ambient: SiteAmbient | None


class SiteDetail(SiteRead):
    surveys: list[SiteSurveyRead] = Field(description="newest first")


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
    connection: InstrumentConnection | None = Field(
        default=None, description="how the station reaches it: a serial port with its "
        "settings, or a URL (socket://, rfc2217://, modbus-tcp://)",
    )
    accuracy: list[AccuracyTerm] | None = Field(
        default=None, min_length=1, max_length=20,
        description="the manufacturer's accuracy specification: the bound of one reading is "
        "the sum of the terms; null: none entered",
    )


class InstrumentUpdate(BaseModel):
    """The fields a technician may change; only those given are changed. ``version`` is the
    one read: if the instrument changed since, the edit is refused (409), never merged."""

    version: int = Field(ge=1, description="the instrument's version as read")
    status: InstrumentStatus | None = None
    calibration_interval_days: int | None = Field(default=None, ge=1, le=3650)
    connection: InstrumentConnection | None = Field(default=None, description="null: none")
    accuracy: list[AccuracyTerm] | None = Field(default=None, min_length=1, max_length=20,
                                                description="null: none")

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

    @computed_field(description="not_active unless the status is active; then from "
                    f"calibration_due and today (UTC): overdue, due_soon (within "
                    f"{DUE_SOON_DAYS} days, today included), in_calibration, no_due_date")
    @property
    def calibration_state(self) -> CalibrationState:
        return calibration_state_of(self.status, self.calibration_due, today=utc_today())

    @computed_field(description="days from today (UTC) to calibration_due; negative: overdue")
    @property
    def days_until_due(self) -> int | None:
        if self.calibration_due is None:
            return None
        return (self.calibration_due - utc_today()).days


class CertificateInForce(BaseModel):
    """The instrument's calibration certificate in force when a run was created."""

    model_config = ConfigDict(from_attributes=True)
    id: int
    issuer: str
    certificate_number: str
    calibration_date: date
    due_date: date


class RunInstrumentRead(InstrumentRead):
    """An instrument as a run used it."""

    certificate_in_force: CertificateInForce | None = Field(
        default=None, description="the newest certificate calibrated on or before the day the "
        "run was created (UTC); null: none on file then",
    )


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
            raise ValueError(f"due_date: {self.due_date} must be after calibration_date "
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
    file_name: str | None = Field(description="the certificate document received, if stored")
    file_media_type: str | None = Field(examples=["application/pdf"])
    file_sha256: str | None = Field(description="SHA-256 of the document, hex")


class InstrumentDetail(InstrumentRead):
    certificates: list[InstrumentCertificateRead] = Field(description="newest calibration first")
