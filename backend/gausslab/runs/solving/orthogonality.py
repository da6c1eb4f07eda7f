"""The orthogonality of two coil axes (SCIENCE §2): solver and uncertainty budget.

The corrected double-coil model per repetition by Levenberg–Marquardt, the ambient
interpolated per step, and its uncertainty: the GUM budget of the model at the mean
readings of the current combinations (sensitivities by the implicit-function theorem)
with the type A repeatability and the type B rows of the run's budget, validated by a
Monte Carlo that solves every trial.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from gausslab.budgets import service as budgets
from gausslab.budgets.models import RunBudget
from gausslab.runs.models import Result, Run
from gausslab.runs.plans import current_channel
from gausslab.runs.solving.parameters import (
    ASSUMED_CONSTANT_RELATIVE_U,
    CoilParameters,
    coil_parameters,
)
from gausslab.runs.solving.record import Ambient, StepRecord, _drift_exclusion, _result
from gausslab.runs.solving.uncertainty import (
    TypeA,
    _budget_monte_carlo,
    _budget_tables,
    _repeatability_input,
    _RowInputs,
    _type_a_note,
)
from gausslab.science import orthogonality
from gausslab.science.gum import Budget, certificate_coverage_factor, evaluate_budget
from gausslab.science.measurement import MeasurementModel

# -- orthogonality of two axes (SCIENCE §2) -----------------------------------------------
#: resolution of the scalar magnetometer: the least noise a step mean is credited with, nT
FIELD_RESOLUTION_NT = 0.01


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


@dataclass(frozen=True)
class _PlusRepeatability:
    """A model function plus the type A input (an additive correction of the output)."""

    function: Callable[[Mapping[str, np.ndarray]], np.ndarray]
    name: str

    def __call__(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        return self.function(values) + np.asarray(values[self.name])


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
