"""Uncertainty budget rows, templates and run budgets as the API carries them.

A row states one input of the procedure's measurement model and its uncertainty in one of
four ways: a ``half_width`` (the bound a of a rectangular, triangular or arcsine
distribution), a ``standard_uncertainty`` u, an ``expanded_uncertainty`` U with its
``coverage_factor`` k (normal), or an instrument's ``accuracy`` specification (the terms of
gausslab.lab.accuracy), which the solve evaluates at the run's own readings (e.g. a
voltmeter's ppm of reading at the measured voltage). Which keys a procedure's budget has,
and what each may be, is in :mod:`gausslab.budgets.defaults`; the service checks it.
"""

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from gausslab.lab.accuracy import AccuracyTerm
from gausslab.runs.models import Procedure

Distribution = Literal["rectangular", "normal", "triangular", "arcsine"]

#: The fields that state a row's value and uncertainty (what an edit changes)
VALUE_FIELDS = ("distribution", "value", "half_width", "standard_uncertainty",
                "expanded_uncertainty", "coverage_factor", "accuracy")


class BudgetRow(BaseModel):
    """One input of a budget: what it is, its distribution and uncertainty, and its source."""

    model_config = ConfigDict(from_attributes=True)

    key: str = Field(min_length=1, max_length=40, pattern=r"^[A-Za-z][A-Za-z0-9_]*$",
                     description="the model input this row states, e.g. voltmeter, shunt",
                     examples=["magnetometer"])
    quantity: str = Field(default="", max_length=200, examples=["Magnetometer accuracy"])
    symbol: str = Field(default="", max_length=40, examples=["δB"])
    unit: str = Field(default="", max_length=20, description="the unit of the row's value "
                      "and uncertainty (fixed per key)", examples=["nT"])
    distribution: Distribution = "rectangular"
    value: float | None = Field(
        default=None, allow_inf_nan=False,
        description="the estimate, for a row that has one (the shunt's resistance R in Ω; a "
        "coil constant or angle for information)")
    half_width: float | None = Field(
        default=None, ge=0, allow_inf_nan=False,
        description="the bound a of a rectangular (u = a/√3), triangular (a/√6) or arcsine "
        "(a/√2) distribution")
    standard_uncertainty: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    expanded_uncertainty: float | None = Field(
        default=None, ge=0, allow_inf_nan=False,
        description="U of a normal distribution, with coverage_factor k (u = U/k)")
    coverage_factor: float | None = Field(default=None, gt=0, le=10, allow_inf_nan=False)
    accuracy: list[AccuracyTerm] | None = Field(
        default=None, min_length=1, max_length=20,
        description="an accuracy specification (ppm of reading, ppm of range, absolute "
        "terms): u is evaluated at the run's reading when the budget is solved")
    source: str = Field(
        default="entered", max_length=60,
        description="where the value comes from: entered | instrument:<kind> | "
        "certificate:<kind> | site | parameters | type A (solve)")
    note: str = Field(default="", max_length=2000,
                      description="where the value came from, in words")


class BudgetTemplateCreate(BaseModel):
    """A new version of a procedure's template; ``based_on_version`` is the newest version
    read: if another was stored since, the request is refused (409), never merged."""

    procedure: Procedure
    name: str = Field(min_length=1, max_length=200)
    rows: list[BudgetRow] = Field(min_length=1, max_length=50)
    note: str = Field(default="", max_length=2000)
    based_on_version: int = Field(ge=1, description="the newest version as read")


class BudgetTemplateRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    procedure: Procedure
    version: int
    name: str
    rows: list[BudgetRow]
    note: str
    created_by_email: str | None = Field(description="null for the built-in version 1")
    created_at: datetime


class RunBudgetCreate(BaseModel):
    """A new version of a run's budget (before solving); ``version`` is the one read."""

    version: int = Field(ge=1, description="the run budget's newest version as read")
    rows: list[BudgetRow] = Field(min_length=1, max_length=50)
    note: str = Field(default="", max_length=2000)


class RunBudgetRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    run_id: int
    version: int
    template_id: int | None
    template_version: int | None
    rows: list[BudgetRow] = Field(
        description="values resolved from the run's instruments, certificates in force, site "
        "and coil parameters (source and note say where each came from), as edited since")
    note: str
    created_by_email: str | None = Field(description="null when created by the solve")
    created_at: datetime
    editable: bool = Field(default=False,
                           description="true until the run's solve starts; then it is fixed")
