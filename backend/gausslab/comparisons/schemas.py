from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field


class EntryCreate(BaseModel):
    """One laboratory's result for one measurand, as that laboratory reported it. With
    ``run_id`` and no value, the value, U and k are those of our run's result."""

    measurand: str = Field(min_length=1, max_length=100, examples=["X (N-S)"])
    laboratory: str = Field(min_length=1, max_length=200, examples=["PTB"])
    method: str = Field(min_length=1, max_length=300, examples=["NMR"])
    value: float | None = Field(default=None, allow_inf_nan=False)
    expanded_uncertainty: float | None = Field(default=None, gt=0, allow_inf_nan=False)
    coverage_factor: float = Field(default=2.0, gt=0, le=10, allow_inf_nan=False)
    is_reference: bool = Field(default=False, description="the result the others are "
                               "compared with (one per measurand)")
    run_id: int | None = Field(default=None, description="our run, when the entry is ours")
    note: str = Field(default="", max_length=2000)


class EntryRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    measurand: str
    laboratory: str
    method: str
    value: float
    expanded_uncertainty: float
    coverage_factor: float
    is_reference: bool
    run_id: int | None
    note: str


class ComparisonCreate(BaseModel):
    title: str = Field(min_length=1, max_length=200)
    quantity: str = Field(min_length=1, max_length=100, examples=["coil constant"])
    unit: str = Field(min_length=1, max_length=20, examples=["nT/A"])
    description: str = Field(default="", max_length=5000)
    entries: list[EntryCreate] = Field(default_factory=list, max_length=500)


class ComparisonRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    title: str
    quantity: str
    unit: str
    description: str
    created_at: datetime


class EntryOutcome(BaseModel):
    """An entry against its measurand's reference; uncertainties at k = 2."""

    entry: EntryRead
    expanded_uncertainty_k2: float
    difference: float = Field(description="x − x_ref in the comparison's unit")
    relative_difference_ppm: float | None
    normalised_error: float = Field(description="E_n = (x − x_ref)/√(U² + U_ref²), k = 2")
    satisfactory: bool = Field(description="|E_n| ≤ 1")
    bands_overlap: bool


class MeasurandComparison(BaseModel):
    measurand: str
    reference: EntryRead | None
    reference_expanded_uncertainty_k2: float | None
    outcomes: list[EntryOutcome] = Field(description="every other entry of the measurand; "
                                         "empty without a reference")


class ComparisonDetail(ComparisonRead):
    entries: list[EntryRead]
    measurands: list[MeasurandComparison]
