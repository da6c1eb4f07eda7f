"""Coil constant of one axis from a scalar magnetometer (SCIENCE §1, thesis 3.2, 3.4).

A scalar magnetometer at the coil centre reads |B_E + S*I*a|; with eps the angle
between the coil axis and the ambient field (eq. 17)

    B^2 = (I*S + B_E*sin(eps))^2 + (B_E*cos(eps))^2  =  B_E^2 + S^2*I^2 + 2*S*B_E*sin(eps)*I.

Two non-zero currents give the closed form (eq. 20); N current levels give the
linear least-squares problem B_k^2 - B_E,k^2 = a*I_k^2 + b*I_k with a = S^2 and
b = 2*S*B_E*sin(eps).  A calibration sequence (Table 8: zero, +I1, -I2, repeated
>= 50 times) is reduced by :func:`solve_coil_constant_sequence` to one constant
per repetition and their statistics.

Units: field nT, current A, constant nT/A, time s, voltage V, resistance ohm.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gausslab.science.gum import Budget, coverage_factor, evaluate_budget
from gausslab.science.measurement import Input, Magnetometer, MeasurementModel, Shunt, Voltmeter

#: A step is a zero-current (ambient) step when |I| <= this fraction of the largest |I|.
ZERO_CURRENT_FRACTION = 1e-3


def _as_float_array(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return a


def _s_squared(i1, i2, b1, b2, be):
    """S^2 from eq. 20; works on real and complex arrays (complex-step derivatives)."""
    return (i1 * b2**2 - i2 * b1**2 - (i1 - i2) * be**2) / (i1 * i2 * (i2 - i1))


def constant_from_two_currents(*, current1_a, current2_a, field1_nt, field2_nt, ambient_nt):
    """Coil constant from two non-zero currents, closed form (thesis eq. 20).

        S^2 = (I1*B2^2 - I2*B1^2 - (I1 - I2)*B_E^2) / (I1*I2*(I2 - I1))

    Parameters
    ----------
    current1_a, current2_a : array_like
        Currents of the two excitation steps in A (usually +I1 and -I2); broadcast
        together with the fields.
    field1_nt, field2_nt : array_like
        Total field measured during the steps, in nT.
    ambient_nt : array_like
        Ambient field magnitude B_E (zero-current step), in nT.

    Returns
    -------
    ndarray
        S in nT/A, the broadcast shape of the inputs.

    Raises
    ------
    ValueError
        Non-finite input, a zero current, equal currents, or fields the model cannot
        produce (S^2 <= 0).
    """
    i1 = _as_float_array("current1_a", current1_a)
    i2 = _as_float_array("current2_a", current2_a)
    b1 = _as_float_array("field1_nt", field1_nt)
    b2 = _as_float_array("field2_nt", field2_nt)
    be = _as_float_array("ambient_nt", ambient_nt)
    if np.any(i1 == 0) or np.any(i2 == 0):
        raise ValueError("both excitation currents must be non-zero")
    if np.any(i1 == i2):
        raise ValueError("the two currents must differ (eq. 20 divides by I2 - I1)")
    if np.any(b1 <= 0) or np.any(b2 <= 0) or np.any(be <= 0):
        raise ValueError("field magnitudes must be > 0 nT")
    s2 = _s_squared(i1, i2, b1, b2, be)
    if np.any(s2 <= 0):
        raise ValueError(
            "fields inconsistent with the model: S^2 = (I1*B2^2 - I2*B1^2 - (I1-I2)*B_E^2)"
            f"/(I1*I2*(I2-I1)) = {np.min(s2):.6g} nT^2/A^2 <= 0 (check B_E and current signs)")
    return np.sqrt(s2)


@dataclass(frozen=True)
class CoilConstantFit:
    """Least-squares coil constant from N current levels at one ambient.

    Attributes
    ----------
    constant_nt_per_a : float
        S = sqrt(a).
    ambient_along_axis_nt : float
        B_E*sin(eps) = b/(2*S), the ambient component along the coil axis.
    residual_nt : ndarray, shape (K,)
        Model minus measured field per step, in nT.
    residual_rms_nt : float
    """

    constant_nt_per_a: float
    ambient_along_axis_nt: float
    residual_nt: np.ndarray
    residual_rms_nt: float


def constant_least_squares(*, current_a, field_nt, ambient_nt) -> CoilConstantFit:
    """Coil constant from K >= 2 excitation steps by linear least squares.

    Solves B_k^2 - B_E,k^2 = a*I_k^2 + b*I_k for (a, b), weighting each equation by
    1/(2*B_k) so that residuals are in nT to first order.  With two steps it equals
    :func:`constant_from_two_currents`.

    Parameters
    ----------
    current_a : array_like, shape (K,)
        Currents of the excitation steps in A, at least two distinct non-zero values.
    field_nt : array_like, shape (K,)
        Total field per step in nT.
    ambient_nt : float or array_like, shape (K,)
        Ambient field magnitude per step (e.g. interpolated from zero steps) in nT.

    Returns
    -------
    CoilConstantFit
    """
    i = _as_float_array("current_a", current_a)
    b = _as_float_array("field_nt", field_nt)
    if i.ndim != 1 or b.shape != i.shape:
        raise ValueError(f"current_a and field_nt must be 1-D of equal length, got {i.shape}, {b.shape}")
    be = np.broadcast_to(_as_float_array("ambient_nt", ambient_nt), i.shape)
    if np.any(b <= 0) or np.any(be <= 0):
        raise ValueError("field magnitudes must be > 0 nT")
    if np.unique(i[i != 0]).size < 2:
        raise ValueError("need at least two distinct non-zero currents")
    w = 1.0 / (2.0 * b)
    design = np.column_stack([i**2, i]) * w[:, None]
    (a, lin), *_ = np.linalg.lstsq(design, (b**2 - be**2) * w, rcond=None)
    if not a > 0:
        raise ValueError(
            f"fields inconsistent with the model: fitted S^2 = {a:.6g} nT^2/A^2 <= 0 "
            "(check B_E and current signs)")
    s = math.sqrt(a)
    model = np.sqrt(np.maximum(be**2 + a * i**2 + lin * i, 0.0))
    residual = model - b
    return CoilConstantFit(s, lin / (2.0 * s), residual, float(np.sqrt(np.mean(residual**2))))


def effective_sample_size(*, values) -> tuple[float, float]:
    """Effective number of independent observations of a time-ordered series.

    Models the series as AR(1): Var(mean) = s^2/n * (1 + r1)/(1 - r1), hence
    n_eff = n*(1 - r1)/(1 + r1), with r1 the lag-1 sample autocorrelation corrected
    for its first-order bias, r1 + (1 + 3*r1)/n (Marriott & Pope 1954; the raw
    estimate is low by that much for short series and would overstate n_eff).
    Negative r1 is not credited (n_eff = n); fewer than 3 values give n_eff = n.

    Parameters
    ----------
    values : array_like, shape (n,)
        Observations in time order.

    Returns
    -------
    (n_eff, r1) : tuple of float
        n_eff in [1, n]; r1 (bias-corrected) is NaN when not computed.
    """
    x = np.asarray(values, dtype=float)
    n = x.size
    if n < 3:
        return float(n), math.nan
    d = x - x.mean()
    denominator = float(d @ d)
    if denominator == 0.0:
        return float(n), 0.0
    r1 = float(d[:-1] @ d[1:]) / denominator
    r1 = min(r1 + (1.0 + 3.0 * r1) / n, 0.99)
    if r1 <= 0:
        return float(n), r1
    return float(min(n, max(1.0, n * (1.0 - r1) / (1.0 + r1)))), r1


@dataclass(frozen=True)
class CoilConstantResult:
    """Coil constant from a repeated calibration sequence.

    Attributes
    ----------
    constant_nt_per_a : float
        Mean of the used per-repetition constants.
    std_dev_nt_per_a : float
        s, sample standard deviation of the set (the thesis's type A figure).
    std_error_nt_per_a : float
        s/sqrt(n) (GUM type A of the mean for independent repetitions).
    std_error_effective_nt_per_a : float
        s/sqrt(n_effective): type A of the mean allowing for autocorrelation in time.
    n : int
        Number of used repetitions.
    n_effective : float
        n*(1 - r1)/(1 + r1) from the lag-1 autocorrelation r1 (see
        :func:`effective_sample_size`); equals n for uncorrelated repetitions.
    lag1_autocorrelation : float
    repetitions : ndarray, shape (R,)
        Repetition labels, in time order (only labels with excitation steps).
    per_repetition_nt_per_a : ndarray, shape (R,)
        One constant per repetition; NaN for excluded repetitions.
    repetition_time_s : ndarray, shape (R,)
        Mean time of the repetition's excitation steps.
    ambient_nt : ndarray, shape (R,)
        Mean interpolated ambient over the repetition's excitation steps.
    ambient_drift_nt : ndarray, shape (R,)
        Range of the zero-step fields bracketing the repetition (NaN if one side missing).
    ambient_along_axis_nt : ndarray, shape (R,)
        B_E*sin(eps) per repetition (NaN for excluded).
    level_current_a, level_field_nt, level_ambient_nt : ndarray, shape (R, L)
        Excitation steps of each repetition in time order (NaN-padded), for budgets.
    excluded : tuple of (repetition, reason)
    notes : tuple of str
        Conditions that did not exclude anything but should be shown.
    """

    constant_nt_per_a: float
    std_dev_nt_per_a: float
    std_error_nt_per_a: float
    std_error_effective_nt_per_a: float
    n: int
    n_effective: float
    lag1_autocorrelation: float
    repetitions: np.ndarray
    per_repetition_nt_per_a: np.ndarray
    repetition_time_s: np.ndarray
    ambient_nt: np.ndarray
    ambient_drift_nt: np.ndarray
    ambient_along_axis_nt: np.ndarray
    level_current_a: np.ndarray
    level_field_nt: np.ndarray
    level_ambient_nt: np.ndarray
    excluded: tuple[tuple[int, str], ...]
    notes: tuple[str, ...]

    @property
    def degrees_of_freedom(self) -> float:
        """nu = n_effective - 1 for the type A uncertainty of the mean (at least 1)."""
        return max(self.n_effective - 1.0, 1.0)

    def expanded_uncertainty_nt_per_a(self, k: float | None = 2.0, *,
                                      of: Literal["mean", "set"] = "mean",
                                      p: float = 0.95) -> float:
        """Type A expanded uncertainty U = k*u.

        Parameters
        ----------
        k : float or None
            Coverage factor; ``None`` takes k_p from the t-distribution with
            n_effective - 1 degrees of freedom.
        of : {"mean", "set"}
            ``mean``: u = s/sqrt(n_effective) (GUM, autocorrelation allowed for);
            ``set``: u = s, the spread of single repetitions as quoted in the thesis.
        p : float
            Coverage probability when ``k`` is None.
        """
        u = {"mean": self.std_error_effective_nt_per_a, "set": self.std_dev_nt_per_a}[of]
        if k is None:
            k = coverage_factor(p=p, degrees_of_freedom=self.degrees_of_freedom)
        return k * u


def solve_coil_constant_sequence(*, step_repetition, step_current_a, step_field_nt, step_time_s,
                                 drift_limit_nt: float | None = None) -> CoilConstantResult:
    """Coil constant per repetition of a recorded sequence, and their statistics.

    Each repetition is zero, +I1, -I2 (thesis Table 8); more excitation levels and
    extra zero steps are allowed.  The ambient at each excitation step is linearly
    interpolated in time between the nearest zero-current steps before and after (held
    constant where one side is missing, e.g. no final zero step), which follows slow
    ambient drift.  One constant per repetition comes from
    :func:`constant_least_squares` (= eq. 20 for two levels).

    A repetition is excluded, with its reason in ``excluded``, when the ambient range
    over the zero steps bracketing it exceeds ``drift_limit_nt`` ("if large variations
    appear, the measurement is not usable"), when it has fewer than two distinct
    currents, or when its fields are inconsistent with the model (S^2 <= 0).

    Parameters
    ----------
    step_repetition : array_like of int, shape (N,)
        Repetition label of each step.
    step_current_a : array_like, shape (N,)
        Mean current per step in A; |I| <= ZERO_CURRENT_FRACTION*max|I| is a zero step.
    step_field_nt : array_like, shape (N,)
        Mean field per step after the dead band, in nT.
    step_time_s : array_like, shape (N,)
        Step mid-time in s, strictly increasing.
    drift_limit_nt : float, optional
        Maximum allowed ambient range per repetition in nT; ``None`` disables the check.

    Returns
    -------
    CoilConstantResult

    Raises
    ------
    ValueError
        Malformed input, no zero step, or no usable repetition (the reasons are listed).
    """
    rep = _as_float_array("step_repetition", step_repetition)
    if not np.all(rep == np.round(rep)):
        raise ValueError("step_repetition must hold integer labels")
    rep = rep.astype(np.int64)
    current = _as_float_array("step_current_a", step_current_a)
    field = _as_float_array("step_field_nt", step_field_nt)
    time = _as_float_array("step_time_s", step_time_s)
    if rep.ndim != 1 or not (rep.shape == current.shape == field.shape == time.shape):
        raise ValueError("step arrays must be 1-D and of equal length, got shapes "
                         f"{rep.shape}, {current.shape}, {field.shape}, {time.shape}")
    if rep.size < 3:
        raise ValueError(f"need at least 3 steps (zero, +I1, -I2), got {rep.size}")
    if np.any(np.diff(time) <= 0):
        raise ValueError("step_time_s must be strictly increasing")
    if np.any(field <= 0):
        raise ValueError("step_field_nt must be > 0 nT (a scalar magnetometer reads a magnitude)")
    if drift_limit_nt is not None and not drift_limit_nt > 0:
        raise ValueError(f"drift_limit_nt must be > 0 nT, got {drift_limit_nt}")
    i_max = np.max(np.abs(current))
    if i_max == 0:
        raise ValueError("no excitation step: all currents are zero")
    zero = np.abs(current) <= ZERO_CURRENT_FRACTION * i_max
    if not np.any(zero):
        raise ValueError("no zero-current step: the ambient field B_E cannot be measured")

    t_zero, b_zero = time[zero], field[zero]
    ambient = np.interp(time, t_zero, b_zero)  # constant beyond the first/last zero step

    excitation = ~zero
    first = np.unique(rep[excitation], return_index=True)[1]
    labels = rep[excitation][np.sort(first)]  # in order of first excitation step
    level_count = max(int(np.sum(excitation & (rep == r))) for r in labels)
    n_rep = len(labels)
    shape = (n_rep, level_count)
    level_current, level_field, level_ambient = (np.full(shape, np.nan) for _ in range(3))
    constant, along_axis, rep_time, rep_ambient, drift = (np.full(n_rep, np.nan) for _ in range(5))
    excluded: list[tuple[int, str]] = []
    notes: list[str] = []

    for j, r in enumerate(labels):
        label = int(r)
        idx = np.flatnonzero(excitation & (rep == r))
        k = idx.size
        level_current[j, :k], level_field[j, :k], level_ambient[j, :k] = \
            current[idx], field[idx], ambient[idx]
        rep_time[j] = time[idx].mean()
        rep_ambient[j] = ambient[idx].mean()
        t_first, t_last = time[idx[0]], time[idx[-1]]
        before = np.flatnonzero(t_zero < t_first)
        after = np.flatnonzero(t_zero > t_last)
        if before.size and after.size:
            bracket = b_zero[before[-1]:after[0] + 1]
            drift[j] = np.ptp(bracket)
        else:
            side = "after" if before.size else "before"
            notes.append(f"repetition {label}: no zero step {side} it; ambient held constant, "
                         "drift not checked")
        if drift_limit_nt is not None and drift[j] > drift_limit_nt:
            reason = (f"ambient changed by {drift[j]:.3g} nT between the zero steps bracketing it "
                      f"(limit {drift_limit_nt:.3g} nT)")
            excluded.append((label, reason))
            continue
        if np.unique(current[idx]).size < 2:
            reason = f"has {np.unique(current[idx]).size} distinct non-zero current; needs at least 2"
            excluded.append((label, reason))
            continue
        try:
            fit = constant_least_squares(current_a=current[idx], field_nt=field[idx],
                                         ambient_nt=ambient[idx])
        except ValueError as exc:
            excluded.append((label, str(exc)))
            continue
        constant[j], along_axis[j] = fit.constant_nt_per_a, fit.ambient_along_axis_nt

    used = np.isfinite(constant)
    n = int(used.sum())
    if n == 0:
        reasons = "; ".join(f"repetition {r}: {why}" for r, why in excluded)
        raise ValueError(f"no usable repetition ({reasons})")
    values = constant[used]
    mean = float(values.mean())
    if n >= 2:
        s = float(values.std(ddof=1))
    else:
        s = math.nan
        notes.append("only one usable repetition: no type A evaluation possible")
    n_eff, r1 = effective_sample_size(values=values)
    if n_eff < n:
        notes.append(f"repetitions are autocorrelated in time (lag-1 r = {r1:.2f}): "
                     f"type A uses n_eff = {n_eff:.1f} instead of n = {n}")
    return CoilConstantResult(
        constant_nt_per_a=mean, std_dev_nt_per_a=s, std_error_nt_per_a=s / math.sqrt(n),
        std_error_effective_nt_per_a=s / math.sqrt(n_eff), n=n, n_effective=n_eff,
        lag1_autocorrelation=r1, repetitions=labels,
        per_repetition_nt_per_a=constant, repetition_time_s=rep_time, ambient_nt=rep_ambient,
        ambient_drift_nt=drift, ambient_along_axis_nt=along_axis, level_current_a=level_current,
        level_field_nt=level_field, level_ambient_nt=level_ambient, excluded=tuple(excluded),
        notes=tuple(notes),
    )


# -- GUM / Monte Carlo model of eq. 20 at the measurement chain ------------------------------
def _chain_constant(values: Mapping[str, np.ndarray], fixed: Mapping[str, float]) -> np.ndarray:
    """S from the chain inputs; NaN where S^2 <= 0 (a failed trial); complex-step safe.

    ``fixed`` holds the chain quantities that are not uncertain inputs in this model.
    """
    v = {**fixed, **values}
    i1 = (v["V1"] * (1.0 + v["DVM_gain"]) + v["DVM_offset_V"]) / v["R"]
    i2 = (v["V2"] * (1.0 + v["DVM_gain"]) + v["DVM_offset_V"]) / v["R"]
    b_off = v["B_offset"]
    s2 = _s_squared(i1, i2, v["B1"] + b_off, v["B2"] + b_off, v["B_E"] + b_off)
    s = np.sqrt(s2) if np.iscomplexobj(s2) else np.sqrt(np.where(s2 > 0, s2, np.nan))
    return s + v["S_rep"]


def coil_constant_model(*, voltage1_v: float, voltage2_v: float, shunt: Shunt,
                        voltmeter: Voltmeter, field1_nt: float, field2_nt: float,
                        ambient_nt: float, magnetometer: Magnetometer,
                        voltmeter_errors: Literal["independent", "shared"] = "independent",
                        repeatability_nt_per_a: float | None = None,
                        repeatability_dof: float = math.inf) -> MeasurementModel:
    """Measurement model of eq. 20 with I = V/R, for GUM and Monte Carlo.

    Inputs: voltmeter readings V1, V2 over the shunt; shunt R (certificate, normal);
    fields B1, B2, B_E (rectangular, +-ambient stability each); a magnetometer offset
    B_offset shared by all three readings (rectangular, +-accuracy); optionally a
    type A repeatability S_rep added to S.  (For a sequence solved from currents, the
    readings are V = I*R.)

    Parameters
    ----------
    voltage1_v, voltage2_v : float
        Voltmeter readings during the two excitation steps in V.
    shunt : Shunt
        One shunt carries both currents, so it is one input.
    voltmeter : Voltmeter
    field1_nt, field2_nt, ambient_nt : float
        Magnetometer readings in nT.
    magnetometer : Magnetometer
    voltmeter_errors : {"independent", "shared"}
        ``independent``: each reading V1, V2 carries its own rectangular error
        +-(gain*|V| + range term).  ``shared``: one voltmeter's gain error DVM_gain and
        offset DVM_offset_V, common to both readings (systematic over a sequence).
    repeatability_nt_per_a : float, optional
        Type A standard uncertainty of the mean S (e.g. s/sqrt(n_eff)).
    repeatability_dof : float
        Its degrees of freedom (n_eff - 1); finite gives a t-distributed input.

    Returns
    -------
    MeasurementModel
        Output ``S`` in nT/A.
    """
    if voltmeter_errors not in ("independent", "shared"):
        raise ValueError(f"voltmeter_errors must be 'independent' or 'shared', got {voltmeter_errors!r}")
    stab = magnetometer.ambient_stability_nt
    fixed = {"V1": voltage1_v, "V2": voltage2_v, "DVM_gain": 0.0, "DVM_offset_V": 0.0, "S_rep": 0.0}
    if voltmeter_errors == "independent":
        inputs = [
            Input.rectangular("V1", voltage1_v, half_width=voltmeter.half_width_v(voltage1_v),
                              unit="V", description="voltmeter reading over the shunt, step I1"),
            Input.rectangular("V2", voltage2_v, half_width=voltmeter.half_width_v(voltage2_v),
                              unit="V", description="voltmeter reading over the shunt, step I2"),
        ]
    else:
        inputs = [
            Input.rectangular("DVM_gain", 0.0, half_width=1e-6 * voltmeter.gain_ppm, unit="1",
                              description="voltmeter gain error common to both readings"),
            Input.rectangular("DVM_offset_V", 0.0,
                              half_width=1e-6 * voltmeter.range_ppm * voltmeter.range_v, unit="V",
                              description="voltmeter offset common to both readings"),
        ]
    inputs += [
        Input.normal("R", shunt.resistance_ohm, expanded_uncertainty=shunt.expanded_uncertainty_ohm,
                     k=shunt.coverage_factor, unit="ohm", description="shunt resistance (certificate)"),
        Input.rectangular("B1", field1_nt, half_width=stab, unit="nT",
                          description="field in step I1 (ambient stability)"),
        Input.rectangular("B2", field2_nt, half_width=stab, unit="nT",
                          description="field in step I2 (ambient stability)"),
        Input.rectangular("B_E", ambient_nt, half_width=stab, unit="nT",
                          description="ambient field, zero step (ambient stability)"),
        Input.rectangular("B_offset", 0.0, half_width=magnetometer.accuracy_nt, unit="nT",
                          description="magnetometer offset common to all readings (accuracy)"),
    ]
    if repeatability_nt_per_a is not None:
        description = "repeatability of the mean constant (type A)"
        inputs.append(
            Input.type_a("S_rep", 0.0, standard_error=repeatability_nt_per_a,
                         degrees_of_freedom=repeatability_dof, unit="nT/A", description=description)
            if math.isfinite(repeatability_dof) else
            Input.normal("S_rep", 0.0, standard_uncertainty=repeatability_nt_per_a, unit="nT/A",
                         description=description))
    for inp in inputs:
        fixed.pop(inp.name, None)
    model = MeasurementModel("S", "nT/A", tuple(inputs),
                             functools.partial(_chain_constant, fixed=fixed))
    if not np.isfinite(model.evaluate()):
        raise ValueError("fields inconsistent with the model: S^2 <= 0 at the estimates "
                         "(check B_E and current signs)")
    return model


def _least_squares_constant(values: Mapping[str, np.ndarray], k: int) -> np.ndarray:
    """S from K readings by the weighted normal equations of :func:`constant_least_squares`.

    Written out (2x2) so that it is vectorised over trials and complex-step safe.
    """
    i = np.stack([np.asarray(values[f"I{j}"]) for j in range(k)])
    b = np.stack([np.asarray(values[f"B{j}"]) for j in range(k)])
    w = 1.0 / (2.0 * b)
    x1, x2, y = i * i * w, i * w, (b * b - np.asarray(values["B_E"]) ** 2) * w
    n11, n12, n22 = (x1 * x1).sum(0), (x1 * x2).sum(0), (x2 * x2).sum(0)
    g1, g2 = (x1 * y).sum(0), (x2 * y).sum(0)
    a = (n22 * g1 - n12 * g2) / (n11 * n22 - n12 * n12)
    return np.sqrt(a) if np.iscomplexobj(a) else np.sqrt(np.where(a > 0, a, np.nan))


def coil_constant_readings_model(*, current_a, field_nt, ambient_nt: float, current_u_a: float,
                                 field_u_nt: float, ambient_u_nt: float) -> MeasurementModel:
    """Model of S from K >= 2 readings with independent normal inputs (the calculator's model).

    Inputs ``I0..``, ``B0..`` (each reading's current and field) and ``B_E``, with the
    given standard uncertainties; S as in :func:`constant_least_squares` (eq. 20 for
    K = 2).  Prefer :func:`coil_constant_model` when the instruments are known.

    Parameters
    ----------
    current_a, field_nt : array_like, shape (K,)
    ambient_nt : float
    current_u_a, field_u_nt, ambient_u_nt : float
        Standard uncertainties in A and nT.

    Returns
    -------
    MeasurementModel
        Output ``S`` in nT/A.
    """
    constant_least_squares(current_a=current_a, field_nt=field_nt, ambient_nt=ambient_nt)  # validates
    i, b = np.asarray(current_a, dtype=float), np.asarray(field_nt, dtype=float)
    for name, u in (("current_u_a", current_u_a), ("field_u_nt", field_u_nt),
                    ("ambient_u_nt", ambient_u_nt)):
        if not (math.isfinite(u) and u >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {u}")
    k = i.size
    inputs = [Input.normal(f"I{j}", i[j], standard_uncertainty=current_u_a, unit="A",
                           description=f"current, reading {j}") for j in range(k)]
    inputs += [Input.normal(f"B{j}", b[j], standard_uncertainty=field_u_nt, unit="nT",
                            description=f"field, reading {j}") for j in range(k)]
    inputs.append(Input.normal("B_E", float(ambient_nt), standard_uncertainty=ambient_u_nt,
                               unit="nT", description="ambient field (zero-current step)"))
    return MeasurementModel("S", "nT/A", tuple(inputs), functools.partial(_least_squares_constant, k=k))


def coil_constant_budget(**kwargs) -> Budget:
    """GUM budget of eq. 20 at the measurement chain; arguments as :func:`coil_constant_model`."""
    return evaluate_budget(model=coil_constant_model(**kwargs))


def analytic_sensitivities(*, current1_a, current2_a, field1_nt, field2_nt, ambient_nt
                           ) -> dict[str, np.ndarray]:
    """Analytic partial derivatives of S (eq. 20) with respect to I1, I2, B1, B2, B_E.

    The thesis (eq. 23–27) omits dS/dB1 and prints dS/dI1 twice; these are complete
    and are checked against complex-step derivatives in the tests.  With
    D = I1*I2*(I2 - I1):

        dS/dB1 = -B1/(S*I1*(I2 - I1))      dS/dB2 = B2/(S*I2*(I2 - I1))
        dS/dB_E = B_E/(S*I1*I2)
        dS/dI1 = (I1^2*B2^2 - (I1 - I2)^2*B_E^2 + B1^2*(I2^2 - 2*I1*I2)) / (2*S*I2*I1^2*(I2 - I1)^2)
        dS/dI2 = (I2^2*B1^2 - (I1 - I2)^2*B_E^2 + B2^2*(I1^2 - 2*I1*I2)) / (2*S*I1*I2^2*(I2 - I1)^2)

    Returns
    -------
    dict
        Keys ``"I1", "I2", "B1", "B2", "B_E"``; values in nT/A per A or per nT.
    """
    i1, i2 = np.asarray(current1_a, float), np.asarray(current2_a, float)
    b1, b2, be = np.asarray(field1_nt, float), np.asarray(field2_nt, float), np.asarray(ambient_nt, float)
    s = constant_from_two_currents(current1_a=i1, current2_a=i2, field1_nt=b1, field2_nt=b2,
                                   ambient_nt=be)
    d = i2 - i1
    return {
        "I1": (i1**2 * b2**2 - d**2 * be**2 + b1**2 * (i2**2 - 2 * i1 * i2)) / (2 * s * i2 * i1**2 * d**2),
        "I2": (i2**2 * b1**2 - d**2 * be**2 + b2**2 * (i1**2 - 2 * i1 * i2)) / (2 * s * i1 * i2**2 * d**2),
        "B1": -b1 / (s * i1 * d),
        "B2": b2 / (s * i2 * d),
        "B_E": be / (s * i1 * i2),
    }
