"""The coil constant (SCIENCE §1): solver and uncertainty budget.

The closed form per repetition (thesis eq. 20, science.coil_constant), and its
uncertainty: the GUM budget of the measurement chain (coil_constant_model at the mean step
readings, the current measured over a shunt or read back from the source) with the type A
repeatability and the type B rows of the run's budget, validated by Monte Carlo.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from gausslab.budgets import service as budgets
from gausslab.budgets.models import RunBudget
from gausslab.runs.models import Result, Run
from gausslab.runs.solving.record import StepRecord, _result
from gausslab.runs.solving.uncertainty import _budget_monte_carlo, _budget_tables
from gausslab.science.coil_constant import (
    CoilConstantResult,
    coil_constant_model,
    solve_coil_constant_sequence,
)
from gausslab.science.gum import Budget, certificate_coverage_factor, evaluate_budget
from gausslab.science.measurement import Magnetometer, MeasurementModel, Shunt, Voltmeter


# -- coil constant (SCIENCE §1) -----------------------------------------------------------
def solve_coil_constant(session: Session, run: Run) -> Result:
    record = StepRecord(session, run)
    field, current = record.means("field_nt"), record.means("current_a")
    # A step without readings after its dead band cannot contribute; the solver then
    # excludes the repetition it belonged to, and says so.
    measured = (field.count > 0) & (current.count > 0)
    solved = solve_coil_constant_sequence(
        step_repetition=record.repetition[measured],
        step_current_a=current.mean[measured],
        step_field_nt=field.mean[measured],
        step_time_s=field.mid_time_s[measured],
        drift_limit_nt=run.parameters.get("drift_limit_nt"),
    )
    # Repetitions that drift in time are not independent: u = s/sqrt(n_eff).
    u_a = solved.std_error_effective_nt_per_a
    if not math.isfinite(u_a):
        raise ValueError("no type A uncertainty: " + "; ".join(solved.notes))
    # The newest version of the run's budget (version 1 resolved now if nobody read it).
    budget = budgets.run_budget(session, run, actor=None)
    evaluated = _coil_constant_uncertainty(budget, solved)
    gum = evaluated.gum
    coverage = certificate_coverage_factor(degrees_of_freedom=gum.effective_degrees_of_freedom)
    result = _result(run, quantity="coil constant", unit="nT/A",
                     value=solved.constant_nt_per_a, u=gum.combined_standard_uncertainty,
                     coverage=coverage, details={
        "method": "closed form per repetition (thesis eq. 20); u: the GUM budget of the "
                  "measurement chain (coil_constant_model at the mean step readings) with the "
                  "type A repeatability s/sqrt(n_eff) and the type B rows of the run's budget "
                  f"version {budget.version}, validated by Monte Carlo",
        "uncertainty_basis": f"GUM (JCGM 100): type A (s/sqrt(n_eff), {solved.n_effective:.1f} "
                             "effective repetitions) and type B (budget version "
                             f"{budget.version}); effective degrees of freedom by "
                             "Welch–Satterthwaite",
        "n": solved.n,
        "n_effective": solved.n_effective,
        "lag1_autocorrelation": solved.lag1_autocorrelation,
        "degrees_of_freedom": gum.effective_degrees_of_freedom,
        "std_dev_nt_per_a": solved.std_dev_nt_per_a,
        "std_error_nt_per_a": solved.std_error_nt_per_a,
        "std_error_effective_nt_per_a": u_a,
        "type_a": {"standard_uncertainty": u_a,
                   "degrees_of_freedom": solved.degrees_of_freedom},
        "per_repetition_nt_per_a": solved.per_repetition_nt_per_a,
        "repetition_time_s": solved.repetition_time_s,
        "excluded": [[int(r), str(why)] for r, why in solved.excluded],
        "samples_per_step": field.count.tolist(),
        "steps_without_readings": np.flatnonzero(~measured).tolist(),
        "abandoned_steps": [[s.index, s.note or ""] for s in record.abandoned],
        "budget": evaluated.details(budget),
        "monte_carlo": evaluated.monte_carlo,
        "gum_validated": evaluated.gum_validated,
        "notes": list(solved.notes),
    })
    result.budget_id = budget.id
    return result


# -- the coil constant's budget: GUM and Monte Carlo (SCIENCE §6, §7) ----------------------
#: coil_constant_model's inputs and the budget rows they come from: current over a shunt
#: (voltmeter, shunt) or read back from the source (current, over a unit "shunt" R ≡ 1 Ω)
_CHAIN_ROWS = {
    "shunt": {"V1": "voltmeter", "V2": "voltmeter", "R": "shunt", "B1": "ambient_stability",
              "B2": "ambient_stability", "B_E": "ambient_stability",
              "B_offset": "magnetometer", "S_rep": "repeatability"},
    "readback": {"V1": "current", "V2": "current", "R": None, "B1": "ambient_stability",
                 "B2": "ambient_stability", "B_E": "ambient_stability",
                 "B_offset": "magnetometer", "S_rep": "repeatability"},
}
_READBACK_DESCRIPTIONS = {
    "V1": ("A", "current source readback, step I1"),
    "V2": ("A", "current source readback, step I2"),
    "R": ("Ω", "unit scale: the current is read back directly, no shunt (no uncertainty)"),
}


def _mean_step_readings(solved: CoilConstantResult) -> dict[str, float]:
    """The mean over the used repetitions of each excitation step's current and field, and
    of the ambient interpolated at them: where the budget is evaluated."""
    used = np.isfinite(solved.per_repetition_nt_per_a)
    current = solved.level_current_a[used]
    finite = np.isfinite(current)
    if not (np.all(finite[:, :2]) and not np.any(finite[:, 2:])):
        raise ValueError("the coil-constant budget (eq. 20) takes two excitation currents per "
                         f"repetition; the repetitions have {sorted(set(finite.sum(1)))}")
    signs = np.sign(current[:, :2])
    if np.any(signs != signs[0]):
        raise ValueError("the coil-constant budget needs the repetitions' excitation steps in "
                         "one order of currents (e.g. +I then −I in each)")
    field = solved.level_field_nt[used][:, :2]
    return {"current1_a": float(current[:, 0].mean()), "current2_a": float(current[:, 1].mean()),
            "field1_nt": float(field[:, 0].mean()), "field2_nt": float(field[:, 1].mean()),
            "ambient_nt": float(np.mean(solved.level_ambient_nt[used][:, :2]))}


def coil_constant_budget_model(*, rows: Sequence[Mapping[str, Any]],
                               readings: Mapping[str, float], repeatability_nt_per_a: float,
                               repeatability_dof: float
                               ) -> tuple[MeasurementModel, dict[str, str | None], str]:
    """coil_constant_model at ``readings`` with each input's distribution and scale from the
    budget row it comes from (rows evaluated at the input's own reading).

    Returns the model, the row key of each input (None: not a row) and how the current was
    measured: ``shunt`` (V = I·R for the voltmeter over the shunt) or ``readback``.
    """
    by_key = {row["key"]: row for row in rows}
    if "voltmeter" in by_key and "shunt" in by_key:
        path, r_ohm = "shunt", float(by_key["shunt"]["value"])
    elif "current" in by_key:
        path, r_ohm = "readback", 1.0
    else:
        raise ValueError("the budget has neither a voltmeter and a shunt row nor a current row")
    model = coil_constant_model(
        voltage1_v=readings["current1_a"] * r_ohm, voltage2_v=readings["current2_a"] * r_ohm,
        shunt=Shunt(r_ohm, 0.0), voltmeter=Voltmeter(), field1_nt=readings["field1_nt"],
        field2_nt=readings["field2_nt"], ambient_nt=readings["ambient_nt"],
        magnetometer=Magnetometer(accuracy_nt=0.0, ambient_stability_nt=0.0),
        repeatability_nt_per_a=repeatability_nt_per_a, repeatability_dof=repeatability_dof)
    keys = _CHAIN_ROWS[path]
    mean_field = (readings["field1_nt"] + readings["field2_nt"] + readings["ambient_nt"]) / 3
    inputs = []
    for inp in model.inputs:
        key = keys[inp.name]
        unit, description = inp.unit, inp.description
        if path == "readback" and inp.name in _READBACK_DESCRIPTIONS:
            unit, description = _READBACK_DESCRIPTIONS[inp.name]
        if key is None or key == "repeatability":
            inputs.append(dataclasses.replace(inp, unit=unit, description=description))
            continue
        row = by_key[key]
        reading = {"magnetometer": mean_field, "shunt": r_ohm}.get(key, inp.estimate)
        inputs.append(dataclasses.replace(
            inp, distribution=row["distribution"],
            scale=budgets.scale(row, reading=reading), unit=unit, description=description,
            coverage_factor=row.get("coverage_factor")
            if row.get("expanded_uncertainty") is not None else None))
    return (MeasurementModel(model.output, model.output_unit, tuple(inputs), model.function),
            keys, path)


@dataclass(frozen=True)
class CoilConstantUncertainty:
    """The GUM budget of a coil-constant result and its Monte Carlo validation."""

    gum: Budget
    model: MeasurementModel
    row_of: dict[str, str | None]
    path: str
    readings: dict[str, float]
    rows: list[dict[str, Any]]
    monte_carlo: dict[str, Any] | None
    gum_validated: bool | None

    def details(self, budget: RunBudget) -> dict[str, Any]:
        gum = self.gum
        rows, inputs = _budget_tables(gum, self.model, self.row_of, self.rows)
        return {
            "budget_id": budget.id, "version": budget.version,
            "model": "coil_constant_model (thesis eq. 20 at the measurement chain, I = V/R)"
                     if self.path == "shunt" else
                     "coil_constant_model with the current source's readback in place of the "
                     "voltmeter reading over a unit shunt",
            "current_measured": "voltmeter over the shunt (V = I·R at the mean currents)"
                                if self.path == "shunt" else "current source readback",
            "readings": self.readings,
            "estimate": gum.estimate, "unit": gum.output_unit,
            "combined_standard_uncertainty": gum.combined_standard_uncertainty,
            "effective_degrees_of_freedom": gum.effective_degrees_of_freedom,
            "coverage_factor_95": gum.coverage_factor(p=0.95),
            "expanded_uncertainty_95": gum.expanded_uncertainty(p=0.95),
            "rows": rows, "inputs": inputs,
        }


def _coil_constant_uncertainty(budget: RunBudget,
                               solved: CoilConstantResult) -> CoilConstantUncertainty:
    readings = _mean_step_readings(solved)
    try:
        model, row_of, path = coil_constant_budget_model(
            rows=budget.rows, readings=readings,
            repeatability_nt_per_a=solved.std_error_effective_nt_per_a,
            repeatability_dof=solved.degrees_of_freedom)
    except (KeyError, ValueError) as exc:
        raise ValueError(f"budget version {budget.version}: {exc}") from None
    gum = evaluate_budget(model=model)
    monte_carlo, validated = None, None
    if gum.combined_standard_uncertainty > 0:
        monte_carlo, validated = _budget_monte_carlo(model, gum)
    return CoilConstantUncertainty(gum, model, row_of, path, readings, list(budget.rows),
                                   monte_carlo, validated)
