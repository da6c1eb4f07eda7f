from datetime import date
from enum import StrEnum

from pydantic import BaseModel, ConfigDict, Field, field_validator


class InstrumentKind(StrEnum):
    overhauser = "overhauser"
    current_source = "current_source"
    voltmeter = "voltmeter"
    shunt = "shunt"
    fluxgate = "fluxgate"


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
    calibration_due: date | None = None


class InstrumentRead(InstrumentBase):
    model_config = ConfigDict(from_attributes=True)
    id: int
