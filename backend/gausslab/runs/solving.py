"""Solving a recorded run: segmentation → per-repetition estimates → result.

One solver per procedure, chosen by :func:`solve`:

- coil constant (SCIENCE §1): closed form per repetition;
- orthogonality (§2): the corrected double-coil model per repetition, Levenberg–Marquardt;
- magnetometer (§4): thesis eq. 33 in the calibrated coil system, no field nulling;
- ambient survey (§5): peak-to-peak in windows → u(B), hour-of-day profile.

All of them read the record through :class:`StepRecord`: only the complete steps (an
interrupted step is kept as ``abandoned`` and repeated, never solved), in plan order, and of
each step only the samples after its dead band. The ambient field at an excitation step is
interpolated in time between the zero steps around it.

The coil constant's, the orthogonality's and the magnetometer calibration's uncertainties
are GUM budgets from the run's newest budget version (gausslab.budgets: the type A
repeatability of the repetitions and the type B rows) of the model at the mean readings: the
coil constant's measurement chain and the double-coil model (sensitivities by the implicit-
function theorem) each validated by a Monte Carlo that evaluates the full model, every trial
solved; eq. 33 of the magnetometer by central differences through its solve, one budget per
reported quantity, no Monte Carlo. The ambient survey's uncertainty is type A (the variation
between its windows); its budget is stored but not used here.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from gausslab import __version__
from gausslab.audit import service as audit
from gausslab.budgets import service as budgets
from gausslab.budgets.models import RunBudget
from gausslab.db import utcnow
from gausslab.lab.models import Site, SiteSurvey
from gausslab.runs.models import Procedure, Result, Run, RunState, RunStep, Sample, StepStatus
from gausslab.runs.plans import current_channel
from gausslab.runs.service import transition
from gausslab.science import magnetometer, montecarlo, orthogonality, timerecords
from gausslab.science.coil_constant import (
    CoilConstantResult,
    coil_constant_model,
    effective_sample_size,
    solve_coil_constant_sequence,
)
from gausslab.science.gum import (
    Budget,
    StatedCoverage,
    certificate_coverage_factor,
    evaluate_budget,
)
from gausslab.science.jointfit import coil_field_nt
from gausslab.science.measurement import (
    Input,
    Magnetometer,
    MeasurementModel,
    Shunt,
    Voltmeter,
)
from gausslab.science.timerecords import StepStatistics, segment_by_schedule, step_statistics

log = logging.getLogger(__name__)

COIL_AXES = ("X", "Y", "Z")
#: the coil-system angles a magnetometer calibration uses, α_XY, α_XZ, α_YZ
ANGLE_KEYS = ("XY", "XZ", "YZ")
DUT_AXES = ("U", "V", "W")
#: relative standard uncertainty of a coil constant given without one (calibrated or
#: approximate), used only to size the orthogonality residual test
ASSUMED_CONSTANT_RELATIVE_U = 1e-4
#: resolution of the scalar magnetometer: the least noise a step mean is credited with, nT
FIELD_RESOLUTION_NT = 0.01
#: an ambient-survey window needs this share of a typical step's readings (drops the
#: partial window at the end of the record)
MIN_WINDOW_SHARE = 0.5
MIN_WINDOW_SAMPLES = 5


# -- the record: complete steps, samples after the dead band ------------------------------
class StepRecord:
    """The complete steps of a run and their samples, segmented by the step schedule.

    A sample belongs to step k when it was taken between ``started_at + dead_band_s`` and
    ``ended_at`` of the k-th complete step; readings in the dead band, and every reading of
    an abandoned step, are not used.
    """

    def __init__(self, session: Session, run: Run) -> None:
        self.session, self.run = session, run
        self.steps: list[RunStep] = [s for s in run.steps if s.status == StepStatus.complete]
        self.abandoned: list[RunStep] = [
            s for s in run.steps if s.status == StepStatus.abandoned
        ]
        if not self.steps:
            raise ValueError("the run recorded no complete steps"
                             + (f" ({len(self.abandoned)} abandoned)" if self.abandoned else ""))
        if run.parameters.get("dead_band_s") is None:
            raise ValueError("the run's parameters give no dead_band_s")
        self.dead_band_s = float(run.parameters["dead_band_s"])
        self.t0 = self.steps[0].started_at
        self.start_s = np.array([self.seconds(s.started_at) for s in self.steps])
        self.end_s = np.array([self.seconds(s.ended_at) for s in self.steps])
        self.repetition = np.array([s.repetition for s in self.steps], dtype=int)
        self._cache: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.steps)

    def seconds(self, t: datetime) -> float:
        return (t - self.t0).total_seconds()

    def time(self, seconds: float) -> datetime:
        return self.t0 + timedelta(seconds=float(seconds))

    def commanded(self, axes: Sequence[str]) -> np.ndarray:
        """Commanded current per step and axis in A, shape (n_steps, len(axes))."""
        def current(step: RunStep, axis: str) -> float:
            if step.currents is not None:
                return float(step.currents.get(axis, 0.0))
            return float(step.commanded_current_a or 0.0)  # a single-axis step
        return np.array([[current(s, a) for a in axes] for s in self.steps]).reshape(-1, len(axes))

    def samples(self, channel: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(time_s, value, step) of a channel's samples in the complete steps, in time order;
        ``step`` indexes :attr:`steps`, −1 in a dead band."""
        if channel not in self._cache:
            rows = self.session.execute(
                select(Sample.time, Sample.value)
                .where(Sample.run_id == self.run.id, Sample.channel == channel,
                       Sample.step.in_([s.index for s in self.steps]))
                .order_by(Sample.time)
            ).all()
            time_s = np.array([self.seconds(t) for t, _ in rows], dtype=float)
            values = np.array([v for _, v in rows], dtype=float)
            step = segment_by_schedule(time_s=time_s, step_start_s=self.start_s,
                                       step_end_s=self.end_s, dead_band_s=self.dead_band_s)
            self._cache[channel] = time_s, values, step
        return self._cache[channel]

    def means(self, channel: str, *, keep: np.ndarray | None = None) -> StepStatistics:
        """Per-step mean, spread, count and mean time of a channel (``keep``: samples to use)."""
        time_s, values, step = self.samples(channel)
        if keep is not None:
            step = np.where(keep, step, -1)
        return step_statistics(time_s=time_s, values=values, step_index=step,
                               n_steps=len(self.steps))

    def details(self, readings: StepStatistics) -> dict[str, Any]:
        """What the record looked like: readings per step, steps left out, abandoned steps."""
        return {
            "samples_per_step": readings.count.tolist(),
            "steps_without_readings": [self.steps[k].index
                                       for k in np.flatnonzero(readings.count == 0)],
            "abandoned_steps": [[s.index, s.note or ""] for s in self.abandoned],
        }

    def too_few(self, what: str) -> ValueError:
        return ValueError(
            f"{what}; the run has {len(self.steps)} complete step(s)"
            + (f" and {len(self.abandoned)} abandoned" if self.abandoned else "")
        )


@dataclass(frozen=True)
class Ambient:
    """The ambient field from the zero steps: interpolated at any time, and the drift
    within the zero steps around a stretch of steps."""

    time_s: np.ndarray
    field_nt: np.ndarray

    @classmethod
    def from_zero_steps(cls, readings: StepStatistics, zero: np.ndarray) -> Ambient:
        use = zero & (readings.count > 0)
        return cls(readings.mid_time_s[use], readings.mean[use])

    def at(self, time_s: np.ndarray) -> np.ndarray:
        """Linear in time between the zero steps; constant beyond the first and last."""
        return np.interp(time_s, self.time_s, self.field_nt)

    def drift_nt(self, first_s: float, last_s: float) -> float:
        """Range of the zero-step fields from the last before ``first_s`` to the first after
        ``last_s``; NaN when one side is missing."""
        before = np.flatnonzero(self.time_s < first_s)
        after = np.flatnonzero(self.time_s > last_s)
        if not (before.size and after.size):
            return math.nan
        return float(np.ptp(self.field_nt[before[-1]:after[0] + 1]))


def _drift_exclusion(drift_nt: float, limit_nt: float | None) -> str | None:
    if limit_nt is not None and drift_nt > limit_nt:
        return (f"ambient changed by {drift_nt:.3g} nT between the zero steps bracketing it "
                f"(limit {limit_nt:.3g} nT)")
    return None


# -- the coil system's parameters ---------------------------------------------------------
@dataclass(frozen=True)
class CoilParameters:
    """Coil constants (and angles) a solve uses, and where they came from."""

    constants_nt_per_a: dict[str, float]
    constants_u_nt_per_a: dict[str, float]
    angles_deg: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    #: the coil system's calibrated parameter set the values came from, if any
    parameter_set_version: int | None = None

    def details(self) -> dict[str, Any]:
        out: dict[str, Any] = {"constants_nt_per_a": self.constants_nt_per_a}
        if self.angles_deg:
            out["angles_deg"] = self.angles_deg
        if self.parameter_set_version is not None:
            out["parameter_set_version"] = self.parameter_set_version
        return out | {"notes": list(self.notes)}


def _positive(name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return number


def coil_parameters(run: Run, axes: Sequence[str], *, with_angles: bool = False
                    ) -> CoilParameters:
    """The constants and angles a solve uses, each from the first source that has it: the
    run's parameters (``constants_nt_per_a``, optionally with ``constants_u_nt_per_a``;
    ``angles_deg``), then the coil system's parameter set in force (the newest version,
    with its standard uncertainties), then the coil system's approximate constants and
    90°; notes say where each came from."""
    given = run.parameters.get("constants_nt_per_a") or {}
    given_u = run.parameters.get("constants_u_nt_per_a") or {}
    calibrated = run.coil_system.current_parameters
    in_set = calibrated.constants if calibrated is not None else {}
    set_angles = calibrated.angles if calibrated is not None else {}
    constants, u, notes, approximate, from_set = {}, {}, [], [], []
    for name in axes:
        if name in given:
            constants[name] = _positive(f"constants_nt_per_a.{name}", given[name])
            u[name] = (_positive(f"constants_u_nt_per_a.{name}", given_u[name])
                       if name in given_u else ASSUMED_CONSTANT_RELATIVE_U * constants[name])
        elif name in in_set:
            what = f"parameter set version {calibrated.version}: constant of axis {name}"
            constants[name] = _positive(what, in_set[name]["value"])
            u[name] = _positive(f"{what} (standard uncertainty)",
                                in_set[name]["standard_uncertainty"])
            from_set.append(name)
        else:
            axis = run.coil_system.axis(name)
            if axis is None:
                raise ValueError(f"coil system {run.coil_system.name!r} has no axis {name!r}")
            constants[name] = _positive(f"approximate constant of axis {name}",
                                        axis.approx_constant_nt_per_a)
            u[name] = ASSUMED_CONSTANT_RELATIVE_U * constants[name]
            approximate.append(name)
    if from_set:
        notes.append(f"coil constants of axis {', '.join(from_set)}: from parameter set "
                     f"version {calibrated.version}")
    if approximate:
        notes.append(f"coil constants of axis {', '.join(approximate)}: the coil system's "
                     "approximate constants (neither the run's parameters nor a calibrated "
                     "parameter set carry them)")
    angles: dict[str, float] = {}
    angles_from_set: list[str] = []
    if with_angles:
        given_angles = run.parameters.get("angles_deg") or {}
        missing = []
        for key in ANGLE_KEYS:
            if key in given_angles:
                angles[key] = _positive(f"angles_deg.{key}", given_angles[key])
            elif key in set_angles:
                angles[key] = _positive(f"parameter set version {calibrated.version}: angle "
                                        f"{key}", set_angles[key]["value"])
                angles_from_set.append(key)
            else:
                angles[key] = 90.0
                missing.append(key)
        if angles_from_set:
            notes.append(f"coil axis angles {', '.join(angles_from_set)}: from parameter set "
                         f"version {calibrated.version}")
        if missing:
            notes.append(f"coil axis angles {', '.join(missing)}: taken as 90° (neither the "
                         "run's parameters nor a calibrated parameter set carry them)")
    used_set = bool(from_set or angles_from_set)
    return CoilParameters(constants, u, angles, tuple(notes),
                          calibrated.version if used_set else None)


# -- type A over repetitions --------------------------------------------------------------
@dataclass(frozen=True)
class TypeA:
    """Mean of per-repetition values and its type A standard uncertainty."""

    mean: float
    n: int
    std_dev: float
    std_error: float
    n_effective: float
    lag1_autocorrelation: float
    standard_uncertainty: float
    degrees_of_freedom: float

    @classmethod
    def of(cls, values: np.ndarray, *, single_u: float, single_dof: float) -> TypeA:
        """s/sqrt(n_eff) (repetitions autocorrelated in time count as fewer, SCIENCE §6);
        one repetition: ``single_u`` with ``single_dof`` (from its fit)."""
        n = len(values)
        if n == 1:
            return cls(float(values[0]), 1, math.nan, math.nan, 1.0, math.nan, single_u,
                       single_dof)
        s = float(np.std(values, ddof=1))
        n_eff, r1 = effective_sample_size(values=values)
        return cls(float(np.mean(values)), n, s, s / math.sqrt(n), n_eff, r1,
                   s / math.sqrt(n_eff), max(n_eff - 1.0, 1.0))

    def details(self) -> dict[str, Any]:
        return {"value": self.mean, "n": self.n, "std_dev": self.std_dev,
                "std_error": self.std_error, "n_effective": self.n_effective,
                "standard_uncertainty": self.standard_uncertainty,
                "degrees_of_freedom": self.degrees_of_freedom}


def _type_a_note(a: TypeA) -> list[str]:
    if a.n > 1 and a.n_effective < a.n:
        return [(f"repetitions are autocorrelated in time (lag-1 r = "
                 f"{a.lag1_autocorrelation:.2f}): type A uses n_eff = {a.n_effective:.1f} "
                 f"instead of n = {a.n}")]
    return []


def _json(value: Any) -> Any:
    """JSON-ready details: numpy to Python, non-finite numbers to None."""
    if isinstance(value, Mapping):
        return {str(k): _json(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return _json(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_json(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, datetime):
        return value.astimezone(UTC).isoformat()
    return value


def _result(run: Run, *, quantity: str, unit: str, value: float, u: float,
            coverage: StatedCoverage, details: dict[str, Any]) -> Result:
    if not (math.isfinite(value) and math.isfinite(u)):
        raise ValueError(f"the solve gave a non-finite {quantity} ({value} ± {u} {unit})")
    return Result(run=run, quantity=quantity, unit=unit, value=float(value),
                  standard_uncertainty=float(u), coverage_factor=coverage.k,
                  expanded_uncertainty=coverage.k * float(u),
                  details=_json({**details, "coverage": coverage.basis}),
                  software_version=__version__)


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
#: Monte Carlo of a coil-constant result: M, the seed (recorded) and the histogram's bins
MONTE_CARLO_TRIALS = 200_000
MONTE_CARLO_SEED = 20_261_214
MONTE_CARLO_BINS = 60
#: n_dig of the GUM validation of a fixed-M run, as the calculators (calculate/service.py):
#: one digit keeps the tolerance above the Monte Carlo noise of 2·10⁵ trials
VALIDATION_DIGITS = 1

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


def _budget_tables(gum: Budget, model: MeasurementModel, row_of: Mapping[str, str | None],
                   budget_rows: Sequence[Mapping[str, Any]]) -> tuple[list[dict], list[dict]]:
    """The budget's rows (each with the inputs it feeds) and the model's inputs, as stored in
    ``Result.details["budget"]``."""
    inputs = [{
        "name": r.quantity, "key": row_of[r.quantity], "description": r.description,
        "unit": r.unit, "estimate": r.estimate, "distribution": r.distribution,
        "scale": inp.scale, "standard_uncertainty": r.standard_uncertainty,
        "degrees_of_freedom": r.degrees_of_freedom, "uncertainty_type": r.uncertainty_type,
        "sensitivity": r.sensitivity, "contribution": r.contribution, "share": r.share,
    } for r, inp in zip(gum.rows, model.inputs)]
    rows = []
    for row in budget_rows:
        mine = [i for i in inputs if i["key"] == row["key"]]
        single = mine[0] if len(mine) == 1 else None
        rows.append({
            "key": row["key"], "quantity": row["quantity"], "symbol": row["symbol"],
            "unit": row["unit"], "distribution": row["distribution"],
            "source": row["source"], "note": row["note"],
            "inputs": [i["name"] for i in mine],
            "standard_uncertainty": single["standard_uncertainty"] if single else None,
            "sensitivity": single["sensitivity"] if single else None,
            # the inputs of one row are independent: contributions add in quadrature
            "contribution": math.sqrt(sum(i["contribution"] ** 2 for i in mine)),
            "share": sum(i["share"] for i in mine),
        })
    return rows, inputs


#: the share of the trials a displayed histogram spans (the far tails would squeeze it)
DISPLAYED_SHARE = 0.999


def _display_histogram(sample: np.ndarray) -> dict[str, Any]:
    """MONTE_CARLO_BINS bins over the central DISPLAYED_SHARE of the successful trials
    (widened by 5 %), and how many trials lie outside them."""
    y = np.sort(sample[np.isfinite(sample)])
    tail = (1 - DISPLAYED_SHARE) / 2
    lo, hi = float(y[int(tail * (y.size - 1))]), float(y[int((1 - tail) * (y.size - 1))])
    pad = 0.05 * (hi - lo) if hi > lo else max(abs(lo), 1.0) * 1e-9
    edges = np.linspace(lo - pad, hi + pad, MONTE_CARLO_BINS + 1)
    counts = np.histogram(y, bins=edges)[0]
    return {"edges": edges, "counts": counts, "outside": int(y.size - counts.sum()),
            "spans": f"the central {DISPLAYED_SHARE:.1%} of the trials"}


def _budget_monte_carlo(model: MeasurementModel, gum: Budget, *,
                               trials: int = MONTE_CARLO_TRIALS) -> tuple[dict, bool]:
    """M trials of the model in blocks (montecarlo.run's streams and seed), summarised with a
    60-bin histogram, and the GUM interval validated against them (JCGM 101 §8)."""
    started = time.perf_counter()
    sample = np.empty(trials)
    block_size = montecarlo.DEFAULT_BLOCK_SIZE
    for block, start in enumerate(range(0, trials, block_size)):
        size = min(block_size, trials - start)
        sample[start:start + size] = montecarlo.evaluate_block(
            model=model, seed=MONTE_CARLO_SEED, block=block, size=size)
    mc = montecarlo.summarize_sample(model=model, sample=sample, seed=MONTE_CARLO_SEED,
                                     block_size=block_size, display_bins=MONTE_CARLO_BINS)
    check = montecarlo.validate_gum(
        estimate=gum.estimate, standard_uncertainty=gum.combined_standard_uncertainty,
        expanded_uncertainty=gum.expanded_uncertainty(p=0.95), mc=mc, n_dig=VALIDATION_DIGITS)
    return {
        "trials": mc.trials, "failed_trials": mc.failed, "seed": mc.seed,
        "block_size": mc.block_size, "mean": mc.mean,
        "standard_uncertainty": mc.standard_uncertainty,
        "coverage_probability": mc.coverage_probability,
        "interval_95": list(mc.interval), "shortest_interval_95": list(mc.shortest_interval),
        "histogram": _display_histogram(sample),
        "gum_interval_95": list(check.gum_interval),
        "validation": {"d_low": check.d_low, "d_high": check.d_high,
                       "tolerance": check.tolerance, "n_dig": VALIDATION_DIGITS,
                       "validated": check.validated},
        "gum_validated": check.validated,
        "software_version": mc.software_version,
        "elapsed_s": time.perf_counter() - started,
    }, check.validated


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


# -- orthogonality of two axes (SCIENCE §2) -----------------------------------------------
@dataclass(frozen=True)
class PairFit:
    """One repetition of an orthogonality sequence, solved."""

    fit: orthogonality.OrthogonalityResult
    covariance_deg2: np.ndarray  # (α, |δ|, γ) from s²(JᵀJ)⁺
    sigma_nt: float  # s of the covariance: residual, or the a-priori noise for an exact fit
    degrees_of_freedom: float
    noise_nt: float  # a-priori noise of one step mean (magnetometer, ambient, constants)
    ambient_nt: float
    currents_a: np.ndarray  # (K, 2) the measured currents of the combinations
    field_nt: np.ndarray  # (K,) the fields as fitted: corrected to the mean ambient


def _fit_pair(*, currents_a: np.ndarray, field_nt: np.ndarray, ambient_nt: np.ndarray,
              field_se_nt: np.ndarray, drift_nt: float, coil: CoilParameters,
              axes: Sequence[str]) -> PairFit:
    """Solve one repetition with the ambient interpolated per step.

    The library takes one B_E: the fit uses the repetition's mean ambient, with each field
    corrected to first order for its step's departure from it, (B_E,k − B̄_E)·∂B/∂B_E at a
    first solution (the ambient direction is taken as fixed; a scalar record cannot see it
    turn). The residual test's noise combines the step means' scatter, the ambient drift
    (rectangular over its range) and the coil constants' uncertainty through ∂B/∂S.
    """
    constants = np.array([coil.constants_nt_per_a[a] for a in axes])
    constants_u = np.array([coil.constants_u_nt_per_a[a] for a in axes])
    mean_ambient = float(np.mean(ambient_nt))

    def predict(angles, *, ambient=mean_ambient, s=constants):
        return orthogonality.orthogonality_fields(
            currents_a=currents_a, constants_nt_per_a=s, ambient_nt=ambient,
            angle_deg=angles[0], ambient_elevation_deg=angles[1], ambient_azimuth_deg=angles[2])

    first = orthogonality.solve_orthogonality(currents_a=currents_a, field_nt=field_nt,
                                              ambient_nt=mean_ambient,
                                              constants_nt_per_a=constants)
    angles = (first.angle_deg, first.ambient_elevation_deg, first.ambient_azimuth_deg)
    d_ambient = (predict(angles, ambient=mean_ambient + 1.0)
                 - predict(angles, ambient=mean_ambient - 1.0)) / 2.0
    corrected = field_nt - (ambient_nt - mean_ambient) * d_ambient
    u_constants2 = np.zeros(len(field_nt))
    for j in range(2):
        h = np.zeros(2)
        h[j] = 1e-6 * constants[j]
        d_s = (predict(angles, s=constants + h) - predict(angles, s=constants - h)) / (2 * h[j])
        u_constants2 += (d_s * constants_u[j]) ** 2
    se = field_se_nt[np.isfinite(field_se_nt)]
    scatter2 = float(np.mean(se**2)) if se.size else FIELD_RESOLUTION_NT**2
    drift2 = (drift_nt / (2 * math.sqrt(3))) ** 2 if math.isfinite(drift_nt) else 0.0
    noise = max(math.sqrt(scatter2 + drift2 + float(np.mean(u_constants2))),
                FIELD_RESOLUTION_NT)

    fit = orthogonality.solve_orthogonality(currents_a=currents_a, field_nt=corrected,
                                            ambient_nt=mean_ambient,
                                            constants_nt_per_a=constants, noise_nt=noise)
    # The covariance of (α, |δ|, γ) in deg² from the Jacobian at the solution.
    solution = np.array([fit.angle_deg, fit.ambient_elevation_deg, fit.ambient_azimuth_deg])
    jacobian = np.empty((len(field_nt), 3))
    for j in range(3):
        h = np.zeros(3)
        h[j] = 1e-3
        jacobian[:, j] = (predict(solution + h) - predict(solution - h)) / 2e-3
    if fit.degrees_of_freedom > 0:
        sigma = math.sqrt(float(np.sum(fit.residual_nt**2)) / fit.degrees_of_freedom)
        dof = float(fit.degrees_of_freedom)
    else:  # an exact fit: its residual says nothing
        sigma, dof = noise, math.inf
    covariance = sigma**2 * np.linalg.pinv(jacobian.T @ jacobian)
    return PairFit(fit, covariance, sigma, dof, noise, mean_ambient, currents_a, corrected)


# -- the orthogonality's budget: GUM and Monte Carlo (SCIENCE §2, §6, §7) ------------------
#: Monte Carlo of an orthogonality result: M trials, each solving the double-coil model by the
#: batched Gauss–Newton of science.orthogonality (the seed is MONTE_CARLO_SEED)
ORTHOGONALITY_MONTE_CARLO_TRIALS = 1_000_000
#: the type A input of the angle: the repeatability of the mean over the repetitions
REPEATABILITY_INPUT = "alpha_rep"


def _pair_readings(used: Sequence[PairFit], commanded: Sequence[np.ndarray]) -> dict[str, Any]:
    """The mean over the used repetitions of each current combination's measured currents and
    fitted field (corrected to its repetition's mean ambient), and the mean of the
    repetitions' ambient: where the budget is evaluated. Combinations are told apart by
    their commanded currents, in the order first recorded."""
    groups: dict[tuple[float, ...], list[tuple[np.ndarray, float]]] = {}
    for pair, steps in zip(used, commanded):
        for command, current, field_nt in zip(steps, pair.currents_a, pair.field_nt):
            groups.setdefault(tuple(float(c) for c in command), []).append((current, field_nt))
    return {
        "commanded_a": [list(command) for command in groups],
        "currents_a": [np.mean([c for c, _ in g], axis=0).tolist() for g in groups.values()],
        "field_nt": [float(np.mean([f for _, f in g])) for g in groups.values()],
        "ambient_nt": float(np.mean([p.ambient_nt for p in used])),
        "repetitions": [len(g) for g in groups.values()],
    }


def _row_input(row: Mapping[str, Any], name: str, estimate: float, *, reading: float, unit: str,
               description: str) -> Input:
    """A model input with the distribution and scale its budget row states at ``reading``."""
    return Input(name, float(estimate), row["distribution"],
                 budgets.scale(row, reading=reading), unit=unit, description=description,
                 coverage_factor=row.get("coverage_factor")
                 if row.get("expanded_uncertainty") is not None else None)


def _repeatability_input(name: str, u: float, dof: float, unit: str,
                         description: str) -> Input:
    """The type A input (t-distributed with its degrees of freedom; normal if infinite)."""
    if math.isfinite(dof):
        return Input.type_a(name, 0.0, standard_error=u, degrees_of_freedom=dof, unit=unit,
                            description=description)
    return Input.normal(name, 0.0, standard_uncertainty=u, unit=unit, description=description)


@dataclass(frozen=True)
class _PlusRepeatability:
    """A model function plus the type A input (an additive correction of the output)."""

    function: Callable[[Mapping[str, np.ndarray]], np.ndarray]
    name: str

    def __call__(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        return self.function(values) + np.asarray(values[self.name])


class _RowInputs:
    """Model inputs made from a run budget's rows, each remembering the row it came from."""

    def __init__(self, rows: Sequence[Mapping[str, Any]], *, needed: Sequence[str]) -> None:
        self.by_key = {row["key"]: row for row in rows}
        if missing := [key for key in needed if key not in self.by_key]:
            raise ValueError(f"the budget has no {', '.join(missing)} row")
        self.inputs: list[Input] = []
        self.row_of: dict[str, str] = {}

    def add(self, key: str, name: str, estimate: float, *, reading: float, unit: str,
            description: str) -> None:
        self.inputs.append(_row_input(self.by_key[key], name, estimate, reading=reading,
                                      unit=unit, description=description))
        self.row_of[name] = key


def orthogonality_budget_model(*, rows: Sequence[Mapping[str, Any]],
                               readings: Mapping[str, Any], axes: Sequence[str],
                               constants_nt_per_a: Mapping[str, float],
                               repeatability_deg: float, repeatability_dof: float
                               ) -> tuple[MeasurementModel, MeasurementModel, dict[str, str]]:
    """The corrected double-coil model (SCIENCE §2) at ``readings`` with each input's
    distribution and scale from the budget row it comes from.

    Inputs: the currents ``I_<A><j>``, ``I_<B><j>`` of each combination j (the current row,
    evaluated at each current), the fields ``B<j>`` and the ambient ``B_E`` (ambient stability,
    one input each), the magnetometer offset ``B_offset`` common to every reading (its
    accuracy at the mean field), the coil constants ``S_<A>``, ``S_<B>`` (estimates: the
    constants the solve used; u: the constant_<axis> rows) and, in the second model only, the
    type A repeatability ``alpha_rep`` added to the angle.

    Returns the model of the solve alone (its function a science.orthogonality.SolvedAngle:
    ``orthogonality_budget`` gives its implicit-function sensitivities), the same model with
    the repeatability (GUM and Monte Carlo) and the budget row of each input.
    """
    first, second = axes
    constant_keys = [f"constant_{first}", f"constant_{second}"]
    built = _RowInputs(rows, needed=("current", "magnetometer", "ambient_stability",
                                     *constant_keys))
    inputs, row_of, add = built.inputs, built.row_of, built.add
    currents = np.asarray(readings["currents_a"], dtype=float)
    fields = np.asarray(readings["field_nt"], dtype=float)
    ambient = float(readings["ambient_nt"])
    k = fields.size

    names_a, names_b, names_f = ([f"I_{first}{j}" for j in range(k)],
                                 [f"I_{second}{j}" for j in range(k)],
                                 [f"B{j}" for j in range(k)])
    for j in range(k):
        for name, axis, current in ((names_a[j], first, currents[j, 0]),
                                    (names_b[j], second, currents[j, 1])):
            add("current", name, current, reading=abs(current), unit="A",
                description=f"current in coil {axis}, combination {j} (the source's readback)")
    for j in range(k):
        add("ambient_stability", names_f[j], fields[j], reading=fields[j], unit="nT",
            description=f"field, combination {j} (ambient stability)")
    add("ambient_stability", "B_E", ambient, reading=ambient, unit="nT",
        description="ambient field, zero steps (ambient stability)")
    add("magnetometer", "B_offset", 0.0, reading=float(np.mean([*fields, ambient])), unit="nT",
        description="magnetometer offset common to all readings (accuracy)")
    for axis, key in zip(axes, constant_keys):
        constant = float(constants_nt_per_a[axis])
        add(key, f"S_{axis}", constant, reading=constant, unit="nT/A",
            description=f"coil constant of axis {axis}")

    def to_physical(v: Mapping[str, np.ndarray]) -> orthogonality.Physical:
        offset = np.asarray(v["B_offset"])
        def stack(names: list[str]) -> np.ndarray:
            return np.stack([np.asarray(v[n]) for n in names], axis=0)

        return orthogonality.Physical(stack(names_a), stack(names_b), stack(names_f) + offset,
                                      np.asarray(v["B_E"]) + offset,
                                      np.asarray(v[f"S_{first}"]),
                                      np.asarray(v[f"S_{second}"]))

    output = f"alpha_{first}{second}"
    solve = orthogonality.SolvedAngle(to_physical)
    physical = MeasurementModel(output, "deg", tuple(inputs), solve)
    repeatability = _repeatability_input(
        REPEATABILITY_INPUT, repeatability_deg, repeatability_dof, "deg",
        "repeatability of the mean angle (type A)")
    row_of[REPEATABILITY_INPUT] = "repeatability"
    full = MeasurementModel(output, "deg", (*inputs, repeatability),
                            _PlusRepeatability(solve, REPEATABILITY_INPUT))
    return physical, full, row_of


def orthogonality_gum(physical: MeasurementModel, full: MeasurementModel) -> Budget:
    """GUM budget of the angle: the solve's sensitivities by the implicit-function theorem at
    the solution (science.orthogonality.orthogonality_budget), 1 for the repeatability."""
    solve = orthogonality.orthogonality_budget(model=physical)
    return evaluate_budget(model=full, sensitivities=np.append(solve.sensitivities, 1.0))


@dataclass(frozen=True)
class OrthogonalityUncertainty:
    """The GUM budget of an orthogonality result and its Monte Carlo validation."""

    gum: Budget
    model: MeasurementModel
    row_of: dict[str, str]
    readings: dict[str, Any]
    rows: list[dict[str, Any]]
    monte_carlo: dict[str, Any] | None
    gum_validated: bool | None
    notes: tuple[str, ...]

    def details(self, budget: RunBudget) -> dict[str, Any]:
        gum = self.gum
        rows, inputs = _budget_tables(gum, self.model, self.row_of, self.rows)
        return {
            "budget_id": budget.id, "version": budget.version,
            "model": "corrected double-coil model (SCIENCE §2) at the mean readings of the "
                     "combinations, solved for the angle; sensitivities by the implicit-"
                     "function theorem at the solution",
            "current_measured": "current source readback",
            "readings": self.readings,
            "estimate": gum.estimate, "unit": gum.output_unit,
            "combined_standard_uncertainty": gum.combined_standard_uncertainty,
            "effective_degrees_of_freedom": gum.effective_degrees_of_freedom,
            "coverage_factor_95": gum.coverage_factor(p=0.95),
            "expanded_uncertainty_95": gum.expanded_uncertainty(p=0.95),
            "rows": rows, "inputs": inputs,
        }


def _orthogonality_uncertainty(budget: RunBudget, used: Sequence[PairFit],
                               commanded: Sequence[np.ndarray], *, axes: Sequence[str],
                               coil: CoilParameters, type_a: TypeA) -> OrthogonalityUncertainty:
    readings = _pair_readings(used, commanded)
    try:
        physical, full, row_of = orthogonality_budget_model(
            rows=budget.rows, readings=readings, axes=axes,
            constants_nt_per_a=coil.constants_nt_per_a,
            repeatability_deg=type_a.standard_uncertainty,
            repeatability_dof=type_a.degrees_of_freedom)
        gum = orthogonality_gum(physical, full)
    except (KeyError, ValueError) as exc:
        raise ValueError(f"budget version {budget.version}: {exc}") from None
    notes = []
    by_key = {row["key"]: row for row in budget.rows}
    for axis in axes:
        row = by_key[f"constant_{axis}"]
        used_value = coil.constants_nt_per_a[axis]
        if row.get("value") is not None and not math.isclose(row["value"], used_value,
                                                              rel_tol=1e-9):
            notes.append(f"the budget's constant_{axis} row states {row['value']:.8g} nT/A; "
                         f"the solve used {used_value:.8g} nT/A (its uncertainty is the row's)")
    monte_carlo, validated = None, None
    if gum.combined_standard_uncertainty > 0:
        monte_carlo, validated = _budget_monte_carlo(
            full, gum, trials=ORTHOGONALITY_MONTE_CARLO_TRIALS)
    return OrthogonalityUncertainty(gum, full, row_of, readings, list(budget.rows),
                                    monte_carlo, validated, tuple(notes))


def solve_orthogonality(session: Session, run: Run) -> Result:
    axes = list(run.axes)
    if len(axes) != 2:
        raise ValueError(f"an orthogonality run drives two axes, this one {axes}")
    record = StepRecord(session, run)
    coil = coil_parameters(run, axes)
    field = record.means("field_nt")
    currents = np.column_stack([record.means(current_channel(a, 2)).mean for a in axes])
    commanded = record.commanded(axes)
    zero = np.all(commanded == 0.0, axis=1)
    measured = (field.count > 0) & np.all(np.isfinite(currents), axis=1)
    excited = ~zero & measured
    if not np.any(zero & measured) or np.count_nonzero(excited) < 3:
        raise record.too_few(
            "an orthogonality solve needs a zero step and at least 3 current combinations "
            f"with readings; it has {np.count_nonzero(zero & measured)} zero step(s) and "
            f"{np.count_nonzero(excited)} combination(s) with readings")
    ambient = Ambient.from_zero_steps(field, zero)
    step_ambient = ambient.at(field.mid_time_s)
    drift_limit = run.parameters.get("drift_limit_nt")

    labels = list(dict.fromkeys(record.repetition[excited].tolist()))  # in time order
    rows, used, used_commanded, excluded = [], [], [], []
    for label in labels:
        idx = np.flatnonzero(excited & (record.repetition == label))
        t = field.mid_time_s[idx]
        drift = ambient.drift_nt(t[0], t[-1])
        row: dict[str, Any] = {"repetition": label, "time_s": float(t.mean()),
                               "time": record.time(t.mean()), "ambient_drift_nt": drift,
                               "steps": [record.steps[k].index for k in idx]}
        rows.append(row)
        if reason := _drift_exclusion(drift, drift_limit):
            excluded.append([label, reason])
            continue
        try:
            pair = _fit_pair(currents_a=currents[idx], field_nt=field.mean[idx],
                             ambient_nt=step_ambient[idx], field_se_nt=field.standard_error[idx],
                             drift_nt=drift, coil=coil, axes=axes)
        except ValueError as exc:  # the science library says what is wrong with the data
            excluded.append([label, str(exc)])
            continue
        fit = pair.fit
        row |= {"angle_deg": fit.angle_deg, "ambient_elevation_deg": fit.ambient_elevation_deg,
                "ambient_azimuth_deg": fit.ambient_azimuth_deg,
                "residual_rms_nt": fit.residual_rms_nt, "noise_nt": pair.noise_nt,
                "ambient_nt": pair.ambient_nt,
                "fit_standard_uncertainty_deg": math.sqrt(pair.covariance_deg2[0, 0]),
                "accepted": fit.accepted}
        if not fit.accepted:
            excluded.append([label, fit.rejection_reason])
            continue
        used.append(pair)
        used_commanded.append(commanded[idx])
    if not used:
        reasons = "; ".join(f"repetition {r}: {why}" for r, why in excluded)
        raise ValueError(f"no usable repetition ({reasons})")

    refused = {label for label, _ in excluded}
    angles = np.array([p.fit.angle_deg for p in used])
    single = used[0]
    a = TypeA.of(angles, single_u=math.sqrt(single.covariance_deg2[0, 0]),
                 single_dof=single.degrees_of_freedom)
    if a.n > 1:
        type_a = f"type A: s/sqrt(n_eff) over the repetitions ({a.n_effective:.1f} effective)"
    else:
        type_a = ("type A from one repetition: u from its Levenberg–Marquardt covariance "
                  "s²(JᵀJ)⁻¹, "
                  + (f"s = residual rms with {single.degrees_of_freedom:g} degrees of freedom"
                     if math.isfinite(single.degrees_of_freedom)
                     else "an exact fit: s = the a-priori noise of a step mean"))
    # The newest version of the run's budget (version 1 resolved now if nobody read it).
    budget = budgets.run_budget(session, run, actor=None)
    evaluated = _orthogonality_uncertainty(budget, used, used_commanded, axes=axes, coil=coil,
                                           type_a=a)
    gum = evaluated.gum
    coverage = certificate_coverage_factor(degrees_of_freedom=gum.effective_degrees_of_freedom)
    residual = np.concatenate([p.fit.residual_nt for p in used])
    result = _result(run, quantity=f"angle between axes {axes[0]} and {axes[1]}", unit="deg",
                     value=a.mean, u=gum.combined_standard_uncertainty, coverage=coverage,
                     details={
        "method": "corrected double-coil model (SCIENCE §2, eq. 21 with sin δ) per repetition, "
                  "Levenberg–Marquardt multi-start; ambient from the zero steps around each "
                  "repetition, interpolated in time; u: the GUM budget of the model at the mean "
                  "readings of the combinations with the type A repeatability and the type B "
                  f"rows of the run's budget version {budget.version}, validated by Monte Carlo "
                  "(each trial solved by the batched Gauss–Newton)",
        "uncertainty_basis": f"GUM (JCGM 100): {type_a}, and type B (budget version "
                             f"{budget.version}: currents, magnetometer, ambient, coil "
                             "constants; sensitivities by the implicit-function theorem at the "
                             "solution); effective degrees of freedom by Welch–Satterthwaite",
        "axes": axes,
        "n": a.n,
        "n_effective": a.n_effective,
        "lag1_autocorrelation": a.lag1_autocorrelation,
        "degrees_of_freedom": gum.effective_degrees_of_freedom,
        "std_dev_deg": a.std_dev,
        "std_error_deg": a.std_error,
        "standard_uncertainty_deg": gum.combined_standard_uncertainty,
        "type_a": {"standard_uncertainty": a.standard_uncertainty,
                   "degrees_of_freedom": a.degrees_of_freedom},
        "per_repetition_deg": [None if r["repetition"] in refused else r["angle_deg"]
                               for r in rows],
        "repetition_time_s": [r["time_s"] for r in rows],
        "repetitions": rows,
        # δ and −δ are indistinguishable from scalar data: |δ| (frame: axis A along x).
        "ambient_elevation_deg": float(np.mean([p.fit.ambient_elevation_deg for p in used])),
        "ambient_azimuth_deg": float(np.mean([p.fit.ambient_azimuth_deg for p in used])),
        # The joint fit's covariance of (α, |δ|, γ) for one repetition: s²(JᵀJ)⁺, the mean
        # over the repetitions used (it shows how the angle and the ambient direction trade)
        "covariance_fit_deg2": {
            "parameters": ["angle_deg", "ambient_elevation_deg", "ambient_azimuth_deg"],
            "matrix": np.mean([p.covariance_deg2 for p in used], axis=0),
            "note": "one repetition's Levenberg–Marquardt covariance, the mean over the "
                    f"{len(used)} repetitions used"},
        "residual_rms_nt": float(np.sqrt(np.mean(residual**2))),
        "excluded": excluded,
        "residual_test": f"a repetition is refused when its residual rms exceeds "
                         f"{orthogonality.REJECTION_FACTOR:g} × the noise of a step mean "
                         "(magnetometer scatter, ambient drift and the coil constants' "
                         "uncertainty, relative "
                         f"{ASSUMED_CONSTANT_RELATIVE_U:g} where none is given)",
        "coil": coil.details(),
        "budget": evaluated.details(budget),
        "monte_carlo": evaluated.monte_carlo,
        "gum_validated": evaluated.gum_validated,
        "notes": [*coil.notes, *_type_a_note(a), *evaluated.notes],
        **record.details(field),
    })
    result.budget_id = budget.id
    return result


# -- tri-axial magnetometer in the coil system (SCIENCE §4) -------------------------------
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


# -- ambient survey (SCIENCE §5) ----------------------------------------------------------
def solve_ambient_survey(session: Session, run: Run) -> Result:
    record = StepRecord(session, run)
    readings = record.means("field_nt")
    time_s, values, step = record.samples("field_nt")
    use = step >= 0
    if not np.any(use):
        raise record.too_few("an ambient survey needs readings after the dead band")
    window_s = _positive("window_s", run.parameters.get("window_s")
                         or run.parameters.get("dwell_s"))
    # Windows start with the survey: the record's time is shifted by the first step's phase
    # in the window grid, and the hour of day shifted back.
    epoch0 = record.t0.timestamp()
    phase = epoch0 % window_s
    min_samples = max(MIN_WINDOW_SAMPLES,
                      math.ceil(MIN_WINDOW_SHARE * np.median(readings.count[readings.count > 0])))
    survey = timerecords.ambient_survey(
        time_s=(epoch0 - phase) + time_s[use], field_nt=values[use], window_s=window_s,
        min_samples=min_samples, utc_offset_s=phase,
    )
    start = [datetime.fromtimestamp(s + phase, UTC) for s in survey.window_start_s]
    u_windows = survey.u_field_nt
    n = len(u_windows)
    notes = []
    if n > 1:
        # u of a median of n windows: sqrt(π/2)·s/√n (normal approximation).
        u = math.sqrt(math.pi / 2) * float(np.std(u_windows, ddof=1)) / math.sqrt(n)
        dof = n - 1.0
        basis = "type A: sqrt(π/2)·s/sqrt(n) of the windows' u (the median of n windows)"
    else:
        u, dof = float(u_windows[0]), math.inf
        basis = "one window: its variation between windows is unknown; u stated as 100 %"
        notes.append("a single window: survey longer for a meaningful typical value")
    coverage = certificate_coverage_factor(degrees_of_freedom=dof)
    mean_field = float(np.mean(values[use]))
    site = run.coil_system.site
    site_survey = site is not None and 0 < mean_field <= MAX_SURVEY_FIELD_NT
    if site is not None:
        notes.append(f"added to the surveys of site {site.name!r}: the mean total field and "
                     f"the largest {window_s:g} s peak-to-peak" if site_survey else
                     f"not added to the surveys of site {site.name!r}: the mean total field "
                     f"{mean_field:g} nT is not a field a site has")
    result = _result(run, quantity="ambient field variation u(B)", unit="nT",
                     value=survey.u_field_typical_nt, u=u, coverage=coverage, details={
        "method": "peak-to-peak of the scalar record in windows → u(B) = pp/(2√3) "
                  "(rectangular); value: the typical (median) window",
        "uncertainty_basis": basis,
        "window_s": window_s,
        "min_samples_per_window": min_samples,
        "n": n,
        "degrees_of_freedom": dof,
        "typical_u_nt": survey.u_field_typical_nt,
        "worst_u_nt": survey.u_field_worst_nt,
        "median_peak_to_peak_nt": survey.median_peak_to_peak_nt,
        "max_peak_to_peak_nt": survey.max_peak_to_peak_nt,
        "windows": [{"start": t, "peak_to_peak_nt": pp, "u_nt": uw, "samples": c}
                    for t, pp, uw, c in zip(start, survey.peak_to_peak_nt, u_windows,
                                            survey.count)],
        "skipped_windows": [datetime.fromtimestamp(s + phase, UTC)
                            for s in survey.skipped_window_start_s],
        "quietest_hour_utc": survey.quietest_hour,
        "hourly_median_peak_to_peak_nt": survey.hourly_median_pp_nt,
        "hourly_windows": survey.hourly_count,
        "mean_field_nt": mean_field,
        "site_id": site.id if site_survey else None,
        "notes": notes,
        **record.details(readings),
    })
    if site_survey:
        session.add(result)  # flushed with the survey (solve() adds it anyway)
        in_use = time_s[use]
        _add_site_survey(session, run, site, measured_at=record.time((in_use[0] + in_use[-1]) / 2),
                         magnitude_nt=mean_field,
                         noise_peak_to_peak_nt=float(survey.max_peak_to_peak_nt),
                         window_s=window_s)
    return result


#: a survey mean above this is no site's field (the registry refuses it), nT
MAX_SURVEY_FIELD_NT = 200_000.0


def _add_site_survey(session: Session, run: Run, site: Site, *, measured_at: datetime,
                     magnitude_nt: float, noise_peak_to_peak_nt: float,
                     window_s: float) -> SiteSurvey:
    """The site's ambient field as the survey run found it (history, audited)."""
    survey = SiteSurvey(site_id=site.id, measured_at=measured_at, magnitude_nt=magnitude_nt,
                        noise_peak_to_peak_nt=noise_peak_to_peak_nt, source="run",
                        run_id=run.id,
                        note=f"ambient survey run {run.id}: mean total field, largest "
                             f"{window_s:g} s peak-to-peak")
    session.add(survey)
    session.flush()
    audit.record(session, actor=None, action="create", entity=survey, changes={
        "site_id": site.id, "run_id": run.id, "source": "run",
        "measured_at": measured_at.astimezone(UTC).isoformat(), "magnitude_nt": magnitude_nt,
        "noise_peak_to_peak_nt": noise_peak_to_peak_nt})
    return survey


# -- the solve task ----------------------------------------------------------------------
SOLVERS: dict[str, Callable[[Session, Run], Result]] = {
    Procedure.coil_constant: solve_coil_constant,
    Procedure.orthogonality: solve_orthogonality,
    Procedure.magnetometer: solve_magnetometer,
    Procedure.ambient_survey: solve_ambient_survey,
}


def solve(sessions: sessionmaker[Session], run_id: int) -> RunState:
    """Solve an acquired run and store its result; returns the state the run ends in."""
    with sessions() as session:
        run = session.get(Run, run_id)
        if run is None or run.state != RunState.acquired:
            return run.state if run else RunState.failed  # solved already, or not ready
        transition(session, run, RunState.solving)
        session.commit()
        try:
            solver = SOLVERS.get(run.procedure)
            if solver is None:
                raise ValueError(f"no solver for the procedure {run.procedure!r}")
            session.add(solver(session, run))
            transition(session, run, RunState.solved)
        except Exception as exc:  # the record stays; the error says why
            log.exception("run %s failed to solve", run_id)
            session.rollback()
            transition(session, run, RunState.failed, error=f"solve failed: {exc}")
        run.finished_at = run.finished_at or utcnow()
        session.commit()
        return run.state
