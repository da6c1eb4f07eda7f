from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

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
    result: ResultRead | None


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
