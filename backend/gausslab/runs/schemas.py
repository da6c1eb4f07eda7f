from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from gausslab.certificates.schemas import CertificateRead
from gausslab.runs.models import Procedure, RunState


class CoilConstantRunCreate(BaseModel):
    """A coil-constant sequence (thesis Table 8): zero, +I, −I steps, repeated."""

    procedure: Literal[Procedure.coil_constant] = Procedure.coil_constant
    coil_system_id: int
    axis: str = Field(min_length=1, max_length=10, examples=["X"])
    current_a: float = Field(gt=0, description="magnitude of the +I and −I steps, A")
    repetitions: int = Field(default=20, ge=2, le=500)
    dwell_s: float = Field(default=20.0, ge=5.0, le=600.0, description="duration of each step")
    dead_band_s: float = Field(default=3.0, ge=0.0, description="settling time dropped after a switch")
    drift_limit_nt: float | None = Field(
        default=20.0, gt=0,
        description="exclude a repetition whose ambient field, read in the zero steps around "
        "it, varies by more than this (nT); null: keep every repetition",
    )

    @model_validator(mode="after")
    def _dead_band_inside_dwell(self) -> "CoilConstantRunCreate":
        if self.dead_band_s >= self.dwell_s:
            raise ValueError(
                f"dead_band_s ({self.dead_band_s} s) must be shorter than dwell_s "
                f"({self.dwell_s} s), or no reading of a step would be used"
            )
        return self


class RunStepRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    index: int
    repetition: int
    commanded_current_a: float
    started_at: datetime
    ended_at: datetime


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
    created_at: datetime


class RunRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    procedure: Procedure
    state: RunState
    coil_system_id: int
    axis_id: int
    axis_name: str
    operator_email: str
    station: str
    parameters: dict[str, Any]
    progress: float
    error: str | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    abort_requested_at: datetime | None
    result: ResultRead | None
    certificate: CertificateRead | None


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
