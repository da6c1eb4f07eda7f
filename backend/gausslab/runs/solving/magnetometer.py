"""A tri-axial magnetometer calibrated in the coil system (SCIENCE §4): solver and budgets.

Thesis eq. 33 per repetition without field nulling, the coil field from the coil system's
constants and angles and the ambient from the zero steps interpolated in time, and its
uncertainty: one GUM budget per reported quantity over the mean sequence of the
repetitions, with its type A repeatability and the type B rows of the run's budget
(sensitivities by central differences through the solve; no Monte Carlo).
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
from gausslab.runs.plans import current_channel
from gausslab.runs.solving.parameters import ANGLE_KEYS, COIL_AXES, CoilParameters, coil_parameters
from gausslab.runs.solving.record import Ambient, StepRecord, _drift_exclusion, _result
from gausslab.runs.solving.uncertainty import (
    TypeA,
    _budget_tables,
    _repeatability_input,
    _RowInputs,
    _type_a_note,
)
from gausslab.science import magnetometer
from gausslab.science.gum import certificate_coverage_factor, evaluate_budget
from gausslab.science.jointfit import coil_field_nt
from gausslab.science.measurement import Input, MeasurementModel

# -- tri-axial magnetometer in the coil system (SCIENCE §4) -------------------------------
DUT_AXES = ("U", "V", "W")
MAGNETOMETER_QUANTITIES = (
    *(f"sensitivity_{a}" for a in DUT_AXES),
    *(f"offset_{a}_nt" for a in DUT_AXES),
    "angle_UV_deg", "angle_UW_deg", "angle_VW_deg",
    "delta1_deg", "delta2_deg", "delta3_deg",
)


def _quantities(cal: magnetometer.CoilMethodCalibration) -> tuple[np.ndarray, np.ndarray]:
    """The reported quantities of one calibration (order of MAGNETOMETER_QUANTITIES) and
    their standard uncertainties from the fit's residual scatter."""
    values = np.concatenate([cal.sensitivity, cal.offset_nt, cal.axis_angles_deg,
                             cal.delta_deg])
    u = np.sqrt(np.concatenate([cal.axis_covariance[:, 1, 1], cal.axis_covariance[:, 0, 0],
                                np.diag(cal.axis_angles_covariance),
                                np.diag(cal.delta_covariance)]))
    return values, u


def _ambient_direction(coil_nt: np.ndarray, field_nt: np.ndarray,
                       ambient_nt: np.ndarray) -> np.ndarray:
    """Ambient direction in the coil frame from the scalar readings of excitation steps.

    B_k² = B_E,k² + 2·B_E,k·(c_k·û) + |c_k|² with the coil field c_k known is linear in û;
    the unconstrained least-squares û is returned, its norm (≈ 1) a check of the coil
    parameters.
    """
    if len(coil_nt) < 3 or np.linalg.matrix_rank(coil_nt, tol=1e-6 * np.abs(coil_nt).max()) < 3:
        raise ValueError("the excitations do not span three directions: the ambient direction "
                         "in the coil frame cannot be found from the scalar magnetometer")
    y = (field_nt**2 - ambient_nt**2 - np.sum(coil_nt**2, axis=1)) / (2.0 * ambient_nt)
    return np.linalg.lstsq(coil_nt, y, rcond=None)[0]


@dataclass(frozen=True)
class MagnetometerData:
    reading_nt: np.ndarray  # (n_steps, 3) device under test U, V, W
    current_a: np.ndarray  # (n_steps, 3) coils X, Y, Z
    field_nt: np.ndarray  # (n_steps,) scalar magnetometer
    ambient_nt: np.ndarray  # (n_steps,) B_E at each step, from the zero steps
    coil_nt: np.ndarray  # (n_steps, 3) coil field in the coil frame
    coil: CoilParameters
    gradient_nt: float
    offset_nt: np.ndarray | None

    def calibrate(self, rows: np.ndarray, excitation: np.ndarray):
        """eq. 33 over the steps ``rows``; the ambient direction (for fitted offsets) from
        the scalar readings of the steps ``excitation``."""
        direction = None
        if self.offset_nt is None:
            direction = _ambient_direction(self.coil_nt[excitation], self.field_nt[excitation],
                                           self.ambient_nt[excitation])
        cal = magnetometer.calibrate_in_coil_system(
            reading_nt=self.reading_nt[rows], current_a=self.current_a[rows],
            coil_constants_nt_per_a=[self.coil.constants_nt_per_a[a] for a in COIL_AXES],
            coil_angles_deg=[self.coil.angles_deg[k] for k in ANGLE_KEYS],
            ambient_nt=self.ambient_nt[rows], gradient_nt=self.gradient_nt,
            offset_nt=self.offset_nt,
            ambient_unit_vector=None if direction is None else direction
            / np.linalg.norm(direction),
        )
        return cal, direction


# -- the magnetometer calibration's budget: GUM (SCIENCE §4, §6) ---------------------------
#: the unit of each reported quantity
MAGNETOMETER_UNITS = {name: "1" if name.startswith("sensitivity") else
                      "nT" if name.endswith("_nt") else "deg"
                      for name in MAGNETOMETER_QUANTITIES}
#: central differences through the eq. 33 solve: the step is this share of the input's u
SENSITIVITY_STEP_PER_U = 1e-3
#: the type A input of each quantity: the repeatability of its mean over the repetitions
QUANTITY_REPEATABILITY_INPUT = "rep"


def _mean_sequence(data: MagnetometerData, used: Sequence[tuple[np.ndarray, np.ndarray]],
                   commanded: np.ndarray) -> tuple[MagnetometerData, np.ndarray, list[Any]]:
    """One sequence of mean readings over the used repetitions: the zero step before, each
    field vector (told apart by its commanded currents) and the zero step after, each the
    mean of the device's readings, the currents, the scalar field and the ambient.

    Returns the sequence, the indices of its excitation steps and each step's key."""
    groups: dict[Any, list[int]] = {}
    for subset, excitation in used:
        for k in subset.tolist():
            if k in excitation:
                key: Any = tuple(float(c) for c in commanded[k])
            else:
                key = "zero before" if k < excitation[0] else "zero after"
            groups.setdefault(key, []).append(k)
    keys = ([k for k in groups if k == "zero before"]
            + [k for k in groups if isinstance(k, tuple)]
            + [k for k in groups if k == "zero after"])

    def mean(values: np.ndarray) -> np.ndarray:
        return np.array([np.mean(values[groups[k]], axis=0) for k in keys])

    current = mean(data.current_a)
    coil = data.coil
    sequence = dataclasses.replace(
        data, reading_nt=mean(data.reading_nt), current_a=current, field_nt=mean(data.field_nt),
        ambient_nt=mean(data.ambient_nt),
        coil_nt=coil_field_nt(current_a=current,
                              constants_nt_per_a=[coil.constants_nt_per_a[a] for a in COIL_AXES],
                              angles_deg=[coil.angles_deg[k] for k in ANGLE_KEYS]))
    excitation = np.array([i for i, k in enumerate(keys) if isinstance(k, tuple)])
    return sequence, excitation, keys


@dataclass(frozen=True)
class MagnetometerBudgetModel:
    """Eq. 33 over the mean sequence as a function of the budget's inputs: each step's coil
    currents ``I_<axis><k>`` and ambient ``B_E<k>``, each field vector's scalar reading
    ``B<k>``, the scalar magnetometer's offset ``B_offset`` (common to all its readings), the
    coil constants ``S_<axis>`` and angles ``alpha_<pair>``; the device's readings are the
    data (their scatter is the type A part)."""

    sequence: MagnetometerData
    excitation: np.ndarray

    def quantities(self, x: Mapping[str, float]) -> np.ndarray:
        """The reported quantities (MAGNETOMETER_QUANTITIES) at the inputs ``x``."""
        n = len(self.sequence.field_nt)
        current = np.array([[x[f"I_{a}{k}"] for a in COIL_AXES] for k in range(n)])
        offset = x["B_offset"]
        ambient = np.array([x[f"B_E{k}"] for k in range(n)]) + offset
        field_nt = ambient.copy()
        field_nt[self.excitation] = [x[f"B{k}"] + offset for k in self.excitation]
        coil = dataclasses.replace(
            self.sequence.coil, constants_nt_per_a={a: x[f"S_{a}"] for a in COIL_AXES},
            angles_deg={k: x[f"alpha_{k}"] for k in ANGLE_KEYS})
        data = dataclasses.replace(
            self.sequence, current_a=current, field_nt=field_nt, ambient_nt=ambient, coil=coil,
            coil_nt=coil_field_nt(current_a=current,
                                  constants_nt_per_a=[coil.constants_nt_per_a[a]
                                                      for a in COIL_AXES],
                                  angles_deg=[coil.angles_deg[k] for k in ANGLE_KEYS]))
        cal, _ = data.calibrate(np.arange(n), self.excitation)
        return _quantities(cal)[0]


@dataclass(frozen=True)
class _OneQuantity:
    """A model function: one reported quantity of the eq. 33 solve plus its type A input
    (evaluated trial by trial)."""

    model: MagnetometerBudgetModel
    index: int
    names: tuple[str, ...]

    def __call__(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        arrays = np.broadcast_arrays(*(np.asarray(values[n], dtype=float) for n in self.names))
        out = np.empty(arrays[0].shape)
        for at in np.ndindex(out.shape):
            x = {n: float(a[at]) for n, a in zip(self.names, arrays)}
            out[at] = self.model.quantities(x)[self.index] + x[QUANTITY_REPEATABILITY_INPUT]
        return out


def magnetometer_budget_inputs(*, rows: Sequence[Mapping[str, Any]], sequence: MagnetometerData,
                               excitation: np.ndarray) -> tuple[list[Input], dict[str, str]]:
    """The type B inputs of the eq. 33 solve over ``sequence`` with each one's distribution
    and scale from the budget row it comes from (estimates: the mean readings and the coil
    parameters the solve used), and the row of each input."""
    built = _RowInputs(rows, needed=("current", "magnetometer", "ambient_stability",
                                     *(f"constant_{a}" for a in COIL_AXES),
                                     *(f"angle_{k}" for k in ANGLE_KEYS)))
    inputs, row_of, add = built.inputs, built.row_of, built.add

    n = len(sequence.field_nt)
    for k in range(n):
        for a, current in zip(COIL_AXES, sequence.current_a[k]):
            add("current", f"I_{a}{k}", current, reading=abs(current), unit="A",
                description=f"current in coil {a}, step {k} of the mean sequence (readback)")
    for k in excitation:
        add("ambient_stability", f"B{k}", sequence.field_nt[k], reading=sequence.field_nt[k],
            unit="nT", description=f"scalar field, field vector {k} (ambient stability)")
    for k in range(n):
        add("ambient_stability", f"B_E{k}", sequence.ambient_nt[k],
            reading=sequence.ambient_nt[k], unit="nT",
            description=f"ambient field at step {k} (ambient stability)")
    add("magnetometer", "B_offset", 0.0,
        reading=float(np.mean(np.r_[sequence.field_nt[excitation], sequence.ambient_nt])),
        unit="nT", description="scalar magnetometer offset common to all readings (accuracy)")
    coil = sequence.coil
    for a in COIL_AXES:
        constant = coil.constants_nt_per_a[a]
        add(f"constant_{a}", f"S_{a}", constant, reading=constant, unit="nT/A",
            description=f"coil constant of axis {a}")
    for key in ANGLE_KEYS:
        angle = coil.angles_deg[key]
        add(f"angle_{key}", f"alpha_{key}", angle, reading=angle, unit="deg",
            description=f"angle between coil axes {key[0]} and {key[1]}")
    return inputs, row_of


def magnetometer_sensitivities(model: MagnetometerBudgetModel,
                               inputs: Sequence[Input]) -> np.ndarray:
    """∂(quantity)/∂(input) by central differences through the eq. 33 solve, shape
    (inputs, quantities); the step is SENSITIVITY_STEP_PER_U of each input's u."""
    x0 = {inp.name: inp.estimate for inp in inputs}
    out = np.zeros((len(inputs), len(MAGNETOMETER_QUANTITIES)))
    for i, inp in enumerate(inputs):
        h = SENSITIVITY_STEP_PER_U * inp.standard_uncertainty
        if not h > 0:
            continue  # no uncertainty: no contribution, whatever its sensitivity
        up = model.quantities(x0 | {inp.name: inp.estimate + h})
        down = model.quantities(x0 | {inp.name: inp.estimate - h})
        out[i] = (up - down) / (2 * h)
    return out


def _magnetometer_budgets(budget: RunBudget, data: MagnetometerData,
                          used: Sequence[tuple[np.ndarray, np.ndarray]], commanded: np.ndarray,
                          stats: Sequence[TypeA]) -> dict[str, dict[str, Any]]:
    """Per reported quantity: its GUM budget (type B rows of the run's budget through the
    eq. 33 solve at the mean sequence, and its type A repeatability)."""
    try:
        sequence, excitation, keys = _mean_sequence(data, used, commanded)
        model = MagnetometerBudgetModel(sequence, excitation)
        inputs, row_of = magnetometer_budget_inputs(rows=budget.rows, sequence=sequence,
                                                    excitation=excitation)
        sensitivities = magnetometer_sensitivities(model, inputs)
    except (KeyError, ValueError) as exc:
        raise ValueError(f"budget version {budget.version}: {exc}") from None
    row_of = row_of | {QUANTITY_REPEATABILITY_INPUT: "repeatability"}
    readings = {"steps": [k if isinstance(k, str) else list(k) for k in keys],
                "currents_a": sequence.current_a, "field_nt": sequence.field_nt,
                "ambient_nt": sequence.ambient_nt, "reading_nt": sequence.reading_nt}
    out = {}
    for j, (name, type_a) in enumerate(zip(MAGNETOMETER_QUANTITIES, stats)):
        unit = MAGNETOMETER_UNITS[name]
        repeatability = _repeatability_input(
            QUANTITY_REPEATABILITY_INPUT, type_a.standard_uncertainty,
            type_a.degrees_of_freedom, unit, f"repeatability of the mean {name} (type A)")
        names = (*(i.name for i in inputs), QUANTITY_REPEATABILITY_INPUT)
        full = MeasurementModel(name, unit, (*inputs, repeatability),
                                _OneQuantity(model, j, names))
        gum = evaluate_budget(model=full, sensitivities=np.append(sensitivities[:, j], 1.0))
        rows, table_inputs = _budget_tables(gum, full, row_of, budget.rows)
        summary = {"estimate": gum.estimate, "unit": unit,
                   "combined_standard_uncertainty": gum.combined_standard_uncertainty,
                   "effective_degrees_of_freedom": gum.effective_degrees_of_freedom,
                   "coverage_factor_95": gum.coverage_factor(p=0.95),
                   "expanded_uncertainty_95": gum.expanded_uncertainty(p=0.95)}
        out[name] = {
            "gum": gum,
            # per quantity: the rows' part (their notes and inputs are in the headline's)
            "summary": summary | {"rows": [
                {k: row[k] for k in ("key", "standard_uncertainty", "sensitivity",
                                     "contribution", "share")} for row in rows]},
            "details": {
                "budget_id": budget.id, "version": budget.version,
                "model": "thesis eq. 33 over the mean sequence of the repetitions (linear "
                         "least squares per sensor axis); sensitivities by central "
                         "differences through the solve",
                "current_measured": "current source readback", "readings": readings,
                **summary, "rows": rows, "inputs": table_inputs},
        }
    return out


def solve_magnetometer(session: Session, run: Run) -> Result:
    record = StepRecord(session, run)
    coil = coil_parameters(run, COIL_AXES, with_angles=True)
    field = record.means("field_nt")
    currents = np.column_stack([record.means(current_channel(a, 3)).mean for a in COIL_AXES])
    # An overloaded axis reads its range limit: that reading of the device is not used.
    over_time, over_flag, _ = record.samples("dut_overload")
    overloaded = over_time[over_flag > 0.5]
    dut = []
    for component in "uvw":
        time_s, _, _ = record.samples(f"dut_{component}_nt")
        dut.append(record.means(f"dut_{component}_nt", keep=~np.isin(time_s, overloaded)))
    reading = np.column_stack([d.mean for d in dut])
    commanded = record.commanded(COIL_AXES)
    zero = np.all(commanded == 0.0, axis=1)
    measured = ((field.count > 0) & np.all(np.isfinite(currents), axis=1)
                & np.all(np.isfinite(reading), axis=1))
    excited = ~zero & measured
    if not np.any(zero & measured) or np.count_nonzero(excited) < 4:
        raise record.too_few(
            "a magnetometer calibration needs a zero step and at least 4 field vectors with "
            f"readings of both magnetometers; it has {np.count_nonzero(zero & measured)} zero "
            f"step(s) and {np.count_nonzero(excited)} field vector(s) with readings")
    ambient = Ambient.from_zero_steps(field, zero)
    given_offset = run.parameters.get("dut_offset_nt")
    data = MagnetometerData(
        reading_nt=reading, current_a=currents, field_nt=field.mean,
        ambient_nt=ambient.at(field.mid_time_s),
        coil_nt=coil_field_nt(current_a=np.nan_to_num(currents),
                              constants_nt_per_a=[coil.constants_nt_per_a[a] for a in COIL_AXES],
                              angles_deg=[coil.angles_deg[k] for k in ANGLE_KEYS]),
        coil=coil, gradient_nt=float(run.parameters.get("gradient_nt") or 0.0),
        offset_nt=None if given_offset is None else np.asarray(given_offset, dtype=float),
    )
    drift_limit = run.parameters.get("drift_limit_nt")
    zero_rows = np.flatnonzero(zero & measured)

    labels = list(dict.fromkeys(record.repetition[excited].tolist()))
    rows, values, single_u, single_dof, excluded, used = [], [], None, math.nan, [], []
    for label in labels:
        exc = np.flatnonzero(excited & (record.repetition == label))
        t = field.mid_time_s[exc]
        drift = ambient.drift_nt(t[0], t[-1])
        # The zero steps around the sequence: ambient readings of the device under test.
        around = [*zero_rows[zero_rows < exc[0]][-1:], *zero_rows[zero_rows > exc[-1]][:1]]
        subset = np.sort(np.r_[around, exc]).astype(int)
        row: dict[str, Any] = {"repetition": label, "time_s": float(t.mean()),
                               "time": record.time(t.mean()), "ambient_drift_nt": drift,
                               "steps": [record.steps[k].index for k in subset]}
        rows.append(row)
        if reason := _drift_exclusion(drift, drift_limit):
            excluded.append([label, reason])
            continue
        try:
            cal, direction = data.calibrate(subset, exc)
        except ValueError as exc_:  # the science library says what is wrong with the data
            excluded.append([label, str(exc_)])
            continue
        value, u = _quantities(cal)
        values.append(value)
        used.append((subset, exc))
        single_u, single_dof = u, float(cal.dof)
        row |= {"residual_rms_nt": cal.residual_rms_nt,
                "ambient_direction_norm": None if direction is None
                else float(np.linalg.norm(direction)),
                **dict(zip(MAGNETOMETER_QUANTITIES, value))}
    if not values:
        reasons = "; ".join(f"repetition {r}: {why}" for r, why in excluded)
        raise ValueError(f"no usable repetition ({reasons})")
    refused = {label for label, _ in excluded}
    per_repetition = np.array(values)  # (n, quantities)
    stats = [TypeA.of(per_repetition[:, j], single_u=float(single_u[j]), single_dof=single_dof)
             for j in range(len(MAGNETOMETER_QUANTITIES))]

    # One fit over every step with readings, the ambient direction from all field vectors.
    all_rows = np.flatnonzero(measured)
    overall, direction = data.calibrate(all_rows, np.flatnonzero(excited))
    overall_value, overall_u = _quantities(overall)

    headline = stats[0]
    type_a = ("type A: s/sqrt(n_eff) over the repetitions" if headline.n > 1 else
              f"type A from one repetition: u from the fit's residual scatter ({single_dof:g} "
              "degrees of freedom per axis)")
    # The newest version of the run's budget (version 1 resolved now if nobody read it).
    budget = budgets.run_budget(session, run, actor=None)
    evaluated = _magnetometer_budgets(budget, data, used, commanded, stats)
    gum = evaluated[MAGNETOMETER_QUANTITIES[0]]["gum"]
    coverage = certificate_coverage_factor(degrees_of_freedom=gum.effective_degrees_of_freedom)
    by_name = dict(zip(MAGNETOMETER_QUANTITIES, stats))
    result = _result(run, quantity="magnetometer calibration", unit="1",
                     value=headline.mean, u=gum.combined_standard_uncertainty,
                     coverage=coverage, details={
        "method": "thesis eq. 33 per repetition in the coil system, without field nulling: "
                  "coil field from the coil system's constants and angles, ambient B_E from "
                  "the scalar magnetometer in the zero steps interpolated in time; linear "
                  "least squares per sensor axis; u of each quantity: the GUM budget of eq. 33 "
                  "over the mean sequence with its type A repeatability and the type B rows of "
                  f"the run's budget version {budget.version}",
        "headline": "value: the sensitivity of sensor axis U (output nT per nT of field, "
                    "dimensionless), mean over the repetitions; every quantity is in "
                    "'quantities', each with its own budget",
        "uncertainty_basis": f"GUM (JCGM 100): {type_a}, and type B (budget version "
                             f"{budget.version}: currents, scalar magnetometer, ambient, coil "
                             "constants and angles; sensitivities by central differences "
                             "through the eq. 33 solve); effective degrees of freedom by "
                             "Welch–Satterthwaite; no Monte Carlo",
        "n": headline.n,
        "n_effective": headline.n_effective,
        "degrees_of_freedom": gum.effective_degrees_of_freedom,
        "type_a": {"standard_uncertainty": headline.standard_uncertainty,
                   "degrees_of_freedom": headline.degrees_of_freedom},
        "budget": evaluated[MAGNETOMETER_QUANTITIES[0]]["details"],
        "sensitivities": [by_name[f"sensitivity_{a}"].mean for a in DUT_AXES],
        "offsets_nt": [by_name[f"offset_{a}_nt"].mean for a in DUT_AXES],
        "axis_angles_deg": {pair: by_name[f"angle_{pair}_deg"].mean
                            for pair in ("UV", "UW", "VW")},
        # Olsen's u1..u3 computed exactly from the fitted axes (see science.magnetometer).
        "olsen_deltas_deg": [by_name[f"delta{k}_deg"].mean for k in (1, 2, 3)],
        "quantities": {
            name: {**s.details(),
                   "standard_uncertainty": evaluated[name]["gum"].combined_standard_uncertainty,
                   "degrees_of_freedom": evaluated[name]["gum"].effective_degrees_of_freedom,
                   "type_a": {"standard_uncertainty": s.standard_uncertainty,
                              "degrees_of_freedom": s.degrees_of_freedom},
                   "budget": evaluated[name]["summary"],
                   "per_repetition": [None if r["repetition"] in refused else r[name]
                                      for r in rows]}
            for name, s in by_name.items()
        },
        "repetition_time_s": [r["time_s"] for r in rows],
        "repetitions": rows,
        "overall_fit": {
            "quantities": {name: {"value": v, "standard_uncertainty": u}
                           for name, v, u in zip(MAGNETOMETER_QUANTITIES, overall_value,
                                                 overall_u)},
            "sensor_axes_in_coil_frame": overall.axes,
            "residual_rms_nt": overall.residual_rms_nt,
            "degrees_of_freedom": overall.dof,
            "steps": len(all_rows),
        },
        "offset": "given (run parameters: dut_offset_nt)" if data.offset_nt is not None
                  else "fitted, with the ambient direction in the coil frame from the scalar "
                       "magnetometer's readings of the field vectors",
        "ambient_unit_vector": None if direction is None
                               else direction / np.linalg.norm(direction),
        "ambient_direction_norm": None if direction is None else np.linalg.norm(direction),
        "ambient_nt": float(np.mean(ambient.field_nt)),
        "gradient_nt": data.gradient_nt,
        "dut_overloaded_samples": int(np.count_nonzero(over_flag > 0.5)),
        "excluded": excluded,
        "coil": coil.details(),
        "notes": [*coil.notes, *_type_a_note(headline)],
        **record.details(field),
    })
    result.budget_id = budget.id
    return result
