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

Uncertainties stored here are type A (the scatter of the repetitions, or of the fit when
there is one repetition); the type B budget and Monte Carlo are separate.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from gausslab import __version__
from gausslab.db import utcnow
from gausslab.runs.models import Procedure, Result, Run, RunState, RunStep, Sample, StepStatus
from gausslab.runs.plans import current_channel
from gausslab.runs.service import transition
from gausslab.science import magnetometer, orthogonality, timerecords
from gausslab.science.coil_constant import effective_sample_size, solve_coil_constant_sequence
from gausslab.science.gum import StatedCoverage, certificate_coverage_factor
from gausslab.science.jointfit import coil_field_nt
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

    def details(self) -> dict[str, Any]:
        out: dict[str, Any] = {"constants_nt_per_a": self.constants_nt_per_a}
        if self.angles_deg:
            out["angles_deg"] = self.angles_deg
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
    """The run's calibrated constants (``parameters.constants_nt_per_a``, optionally with
    ``constants_u_nt_per_a``) and angles (``parameters.angles_deg``), falling back to the coil
    system's approximate constants and to 90°, saying so."""
    given = run.parameters.get("constants_nt_per_a") or {}
    given_u = run.parameters.get("constants_u_nt_per_a") or {}
    constants, u, notes, approximate = {}, {}, [], []
    for name in axes:
        if name in given:
            constants[name] = _positive(f"constants_nt_per_a.{name}", given[name])
        else:
            axis = run.coil_system.axis(name)
            if axis is None:
                raise ValueError(f"coil system {run.coil_system.name!r} has no axis {name!r}")
            constants[name] = _positive(f"approximate constant of axis {name}",
                                        axis.approx_constant_nt_per_a)
            approximate.append(name)
        u[name] = (_positive(f"constants_u_nt_per_a.{name}", given_u[name]) if name in given_u
                   else ASSUMED_CONSTANT_RELATIVE_U * constants[name])
    if approximate:
        notes.append(f"coil constants of axis {', '.join(approximate)}: the coil system's "
                     "approximate constants (the run's parameters carry no calibrated ones)")
    angles: dict[str, float] = {}
    if with_angles:
        given_angles = run.parameters.get("angles_deg") or {}
        missing = [key for key in ANGLE_KEYS if key not in given_angles]
        angles = {key: (_positive(f"angles_deg.{key}", given_angles[key])
                        if key in given_angles else 90.0) for key in ANGLE_KEYS}
        if missing:
            notes.append(f"coil axis angles {', '.join(missing)}: taken as 90° (the run's "
                         "parameters carry no calibrated angles)")
    return CoilParameters(constants, u, angles, tuple(notes))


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
    u = solved.std_error_effective_nt_per_a
    if not math.isfinite(u):
        raise ValueError("no type A uncertainty: " + "; ".join(solved.notes))
    coverage = certificate_coverage_factor(degrees_of_freedom=solved.degrees_of_freedom)
    return _result(run, quantity="coil constant", unit="nT/A", value=solved.constant_nt_per_a,
                   u=u, coverage=coverage, details={
        "method": "closed form per repetition (thesis eq. 20); type A only: s/sqrt(n_eff)",
        "n": solved.n,
        "n_effective": solved.n_effective,
        "lag1_autocorrelation": solved.lag1_autocorrelation,
        "degrees_of_freedom": solved.degrees_of_freedom,
        "std_dev_nt_per_a": solved.std_dev_nt_per_a,
        "std_error_nt_per_a": solved.std_error_nt_per_a,
        "std_error_effective_nt_per_a": u,
        "per_repetition_nt_per_a": solved.per_repetition_nt_per_a,
        "repetition_time_s": solved.repetition_time_s,
        "excluded": [[int(r), str(why)] for r, why in solved.excluded],
        "samples_per_step": field.count.tolist(),
        "steps_without_readings": np.flatnonzero(~measured).tolist(),
        "abandoned_steps": [[s.index, s.note or ""] for s in record.abandoned],
    })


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
    return PairFit(fit, covariance, sigma, dof, noise, mean_ambient)


def solve_orthogonality(session: Session, run: Run) -> Result:
    axes = list(run.axes)
    if len(axes) != 2:
        raise ValueError(f"an orthogonality run drives two axes, this one {axes}")
    record = StepRecord(session, run)
    coil = coil_parameters(run, axes)
    field = record.means("field_nt")
    currents = np.column_stack([record.means(current_channel(a, 2)).mean for a in axes])
    zero = np.all(record.commanded(axes) == 0.0, axis=1)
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
    rows, used, excluded = [], [], []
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
    if not used:
        reasons = "; ".join(f"repetition {r}: {why}" for r, why in excluded)
        raise ValueError(f"no usable repetition ({reasons})")

    refused = {label for label, _ in excluded}
    angles = np.array([p.fit.angle_deg for p in used])
    single = used[0]
    a = TypeA.of(angles, single_u=math.sqrt(single.covariance_deg2[0, 0]),
                 single_dof=single.degrees_of_freedom)
    if a.n > 1:
        basis = "type A: s/sqrt(n_eff) over the repetitions"
    else:
        basis = ("one repetition: u from its Levenberg–Marquardt covariance s²(JᵀJ)⁻¹, "
                 + (f"s = residual rms with {single.degrees_of_freedom:g} degrees of freedom"
                    if math.isfinite(single.degrees_of_freedom)
                    else "an exact fit: s = the a-priori noise of a step mean"))
    coverage = certificate_coverage_factor(degrees_of_freedom=a.degrees_of_freedom)
    residual = np.concatenate([p.fit.residual_nt for p in used])
    return _result(run, quantity=f"angle between axes {axes[0]} and {axes[1]}", unit="deg",
                   value=a.mean, u=a.standard_uncertainty, coverage=coverage, details={
        "method": "corrected double-coil model (SCIENCE §2, eq. 21 with sin δ) per repetition, "
                  "Levenberg–Marquardt multi-start; ambient from the zero steps around each "
                  "repetition, interpolated in time",
        "uncertainty_basis": basis,
        "axes": axes,
        "n": a.n,
        "n_effective": a.n_effective,
        "lag1_autocorrelation": a.lag1_autocorrelation,
        "degrees_of_freedom": a.degrees_of_freedom,
        "std_dev_deg": a.std_dev,
        "std_error_deg": a.std_error,
        "standard_uncertainty_deg": a.standard_uncertainty,
        "per_repetition_deg": [None if r["repetition"] in refused else r["angle_deg"]
                               for r in rows],
        "repetition_time_s": [r["time_s"] for r in rows],
        "repetitions": rows,
        # δ and −δ are indistinguishable from scalar data: |δ| (frame: axis A along x).
        "ambient_elevation_deg": float(np.mean([p.fit.ambient_elevation_deg for p in used])),
        "ambient_azimuth_deg": float(np.mean([p.fit.ambient_azimuth_deg for p in used])),
        "residual_rms_nt": float(np.sqrt(np.mean(residual**2))),
        "excluded": excluded,
        "residual_test": f"a repetition is refused when its residual rms exceeds "
                         f"{orthogonality.REJECTION_FACTOR:g} × the noise of a step mean "
                         "(magnetometer scatter, ambient drift and the coil constants' "
                         "uncertainty, relative "
                         f"{ASSUMED_CONSTANT_RELATIVE_U:g} where none is given)",
        "coil": coil.details(),
        "notes": [*coil.notes, *_type_a_note(a)],
        **record.details(field),
    })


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
    zero = np.all(record.commanded(COIL_AXES) == 0.0, axis=1)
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
    rows, values, single_u, single_dof, excluded = [], [], None, math.nan, []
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
    coverage = certificate_coverage_factor(degrees_of_freedom=headline.degrees_of_freedom)
    basis = ("type A: s/sqrt(n_eff) over the repetitions" if headline.n > 1 else
             f"one repetition: u from the fit's residual scatter ({single_dof:g} degrees of "
             "freedom per axis)")
    by_name = dict(zip(MAGNETOMETER_QUANTITIES, stats))
    return _result(run, quantity="magnetometer calibration", unit="1",
                   value=headline.mean, u=headline.standard_uncertainty, coverage=coverage,
                   details={
        "method": "thesis eq. 33 per repetition in the coil system, without field nulling: "
                  "coil field from the coil system's constants and angles, ambient B_E from "
                  "the scalar magnetometer in the zero steps interpolated in time; linear "
                  "least squares per sensor axis",
        "headline": "value: the sensitivity of sensor axis U (output nT per nT of field, "
                    "dimensionless), mean over the repetitions; every quantity is in "
                    "'quantities'",
        "uncertainty_basis": basis + "; type B (coil parameters, currents, ambient) is "
                                     "not included",
        "n": headline.n,
        "degrees_of_freedom": headline.degrees_of_freedom,
        "sensitivities": [by_name[f"sensitivity_{a}"].mean for a in DUT_AXES],
        "offsets_nt": [by_name[f"offset_{a}_nt"].mean for a in DUT_AXES],
        "axis_angles_deg": {pair: by_name[f"angle_{pair}_deg"].mean
                            for pair in ("UV", "UW", "VW")},
        # Olsen's u1..u3 computed exactly from the fitted axes (see science.magnetometer).
        "olsen_deltas_deg": [by_name[f"delta{k}_deg"].mean for k in (1, 2, 3)],
        "quantities": {
            name: {**s.details(), "per_repetition": [
                None if r["repetition"] in refused else r[name] for r in rows]}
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
    return _result(run, quantity="ambient field variation u(B)", unit="nT",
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
        "mean_field_nt": float(np.mean(values[use])),
        "notes": notes,
        **record.details(readings),
    })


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
