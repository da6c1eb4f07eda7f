"""Uncertainty budgets by the law of propagation of uncertainty (GUM, JCGM 100).

The budget of a :class:`~gausslab.science.measurement.MeasurementModel` has one row
per input: estimate, standard uncertainty, distribution, type A/B, degrees of
freedom, sensitivity coefficient, contribution and share.  Sensitivities come from
complex-step differentiation of the model function (exact to rounding, no step-size
trade-off), from central differences for models that are not analytic, or are
supplied by the caller (e.g. from :func:`implicit_sensitivities` for the outputs of
an iterative solve).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy import stats

from gausslab.science.measurement import MeasurementModel


@dataclass(frozen=True)
class BudgetRow:
    """One line of an uncertainty budget.

    ``contribution`` is u_i(y) = |c_i|*u(x_i) in the output unit.  ``share`` is the
    input's part of u_c^2 including its correlation terms,
    c_i*u_i*sum_j(r_ij*c_j*u_j)/u_c^2; the shares sum to 1 and equal
    (c_i*u_i)^2/u_c^2 for independent inputs.
    """

    quantity: str
    unit: str
    description: str
    estimate: float
    standard_uncertainty: float
    distribution: str
    coverage_factor: float | None
    uncertainty_type: str
    degrees_of_freedom: float
    sensitivity: float
    contribution: float
    share: float


@dataclass(frozen=True)
class Budget:
    """GUM uncertainty budget of one output quantity.

    Attributes
    ----------
    output, output_unit : str
    estimate : float
        y = f(x) at the input estimates.
    rows : tuple of BudgetRow
    correlation : ndarray, shape (n, n)
        Correlation of the inputs used (identity if independent).
    combined_standard_uncertainty : float
        u_c(y) in ``output_unit``.
    effective_degrees_of_freedom : float
        Welch–Satterthwaite nu_eff from the individual contributions; ``inf`` when all
        inputs have infinite degrees of freedom.  (Strictly valid for independent
        inputs; correlated inputs here are type B with nu = inf in practice.)
    """

    output: str
    output_unit: str
    estimate: float
    rows: tuple[BudgetRow, ...]
    correlation: np.ndarray
    combined_standard_uncertainty: float
    effective_degrees_of_freedom: float

    def coverage_factor(self, *, p: float = 0.95) -> float:
        """k_p from the t-distribution with nu_eff degrees of freedom (normal if infinite)."""
        return coverage_factor(p=p, degrees_of_freedom=self.effective_degrees_of_freedom)

    def expanded_uncertainty(self, *, p: float = 0.95, k: float | None = None) -> float:
        """U = k*u_c; ``k`` given explicitly, or k_p for coverage probability ``p``."""
        k = self.coverage_factor(p=p) if k is None else k
        return k * self.combined_standard_uncertainty

    @property
    def sensitivities(self) -> np.ndarray:
        return np.array([row.sensitivity for row in self.rows])


def coverage_factor(*, p: float = 0.95, degrees_of_freedom: float = math.inf) -> float:
    """Coverage factor k_p for a coverage probability ``p`` (two-sided)."""
    if not 0 < p < 1:
        raise ValueError(f"coverage probability must be in (0, 1), got {p}")
    if not degrees_of_freedom > 0:
        raise ValueError(f"degrees of freedom must be > 0, got {degrees_of_freedom}")
    q = 0.5 * (1.0 + p)
    if math.isinf(degrees_of_freedom):
        return float(stats.norm.ppf(q))
    return float(stats.t.ppf(q, degrees_of_freedom))


#: coverage probability of k = 2 for a normal distribution
P_K2 = 0.9545
#: from this many effective degrees of freedom on, k = 2 is stated (t gives k <= 2.05)
LARGE_DEGREES_OF_FREEDOM = 50


@dataclass(frozen=True)
class StatedCoverage:
    """The coverage factor a certificate states, and the sentence that says which it is."""

    k: float
    basis: str


def certificate_coverage_factor(*, degrees_of_freedom: float) -> StatedCoverage:
    """k = 2 (p ≈ 95 %) when nu_eff is large, else k from the t-distribution for p = 95.45 %.

    This is the EA-4/02 practice: with few effective degrees of freedom k = 2 would
    cover less than it claims, so the larger t-factor is stated instead.
    """
    if degrees_of_freedom >= LARGE_DEGREES_OF_FREEDOM:
        return StatedCoverage(2.0, f"k = 2 (normal distribution, coverage probability "
                                   f"approximately 95 %; effective degrees of freedom "
                                   f"{_dof_text(degrees_of_freedom)})")
    k = round(coverage_factor(p=P_K2, degrees_of_freedom=degrees_of_freedom), 2)
    return StatedCoverage(k, f"k = {k:.2f} from the t-distribution with "
                             f"{_dof_text(degrees_of_freedom)} effective degrees of freedom, "
                             "for a coverage probability of approximately 95 %")


def _dof_text(degrees_of_freedom: float) -> str:
    if math.isinf(degrees_of_freedom):
        return "infinite"
    if degrees_of_freedom >= 10_000:  # a type A part too small to count: say so, not 10 digits
        return "above 10 000"
    return f"{degrees_of_freedom:.1f}" if degrees_of_freedom < 100 else f"{degrees_of_freedom:.0f}"


def welch_satterthwaite(*, contributions: np.ndarray, degrees_of_freedom: np.ndarray,
                        combined_standard_uncertainty: float | None = None) -> float:
    """Effective degrees of freedom nu_eff = u_c^4 / sum(u_i^4/nu_i) (GUM G.4.1).

    Parameters
    ----------
    contributions : ndarray, shape (n,)
        u_i(y) = |c_i| u(x_i).
    degrees_of_freedom : ndarray, shape (n,)
        nu_i, ``inf`` allowed.
    combined_standard_uncertainty : float, optional
        u_c; defaults to the root sum of squares of the contributions.
    """
    u_i = np.asarray(contributions, dtype=float)
    nu = np.asarray(degrees_of_freedom, dtype=float)
    u_c = float(np.sqrt(np.sum(u_i**2))) if combined_standard_uncertainty is None \
        else combined_standard_uncertainty
    finite = np.isfinite(nu)
    denominator = float(np.sum(u_i[finite] ** 4 / nu[finite]))
    if denominator == 0.0:
        return math.inf
    return u_c**4 / denominator


def sensitivity_coefficients(*, model: MeasurementModel,
                             method: Literal["complex-step", "central"] = "complex-step"
                             ) -> np.ndarray:
    """Sensitivity coefficients c_i = df/dx_i at the input estimates.

    Parameters
    ----------
    model : MeasurementModel
    method : {"complex-step", "central"}
        ``complex-step``: c_i = Im f(x + i*h*e_i)/h with h = 1e-20*max(1, |x_i|), exact to
        rounding for analytic models; all inputs are perturbed in one vectorised call.
        ``central``: central differences with h = 1e-6*max(|x_i|, u(x_i)), for models
        that are not analytic.

    Returns
    -------
    ndarray, shape (n,)
        In output unit per input unit.
    """
    n = len(model.inputs)
    x = np.array([inp.estimate for inp in model.inputs])
    eye = np.eye(n)
    if method == "complex-step":
        h = 1e-20 * np.maximum(1.0, np.abs(x))
        values = {inp.name: x[i] + 1j * h[i] * eye[i] for i, inp in enumerate(model.inputs)}
        y = np.asarray(model.function(values))
        if not np.iscomplexobj(y):
            raise ValueError("model function dropped the imaginary part; use method='central'")
        return np.broadcast_to(y.imag, (n,)) / h
    if method == "central":
        u = np.array([inp.standard_uncertainty for inp in model.inputs])
        h = 1e-6 * np.maximum(np.abs(x), u)
        h[h == 0] = 1e-6
        up = {inp.name: x[i] + h[i] * eye[i] for i, inp in enumerate(model.inputs)}
        down = {inp.name: x[i] - h[i] * eye[i] for i, inp in enumerate(model.inputs)}
        return (np.asarray(model.function(up)) - np.asarray(model.function(down))) / (2 * h)
    raise ValueError(f"unknown method {method!r}; use 'complex-step' or 'central'")


def implicit_sensitivities(*, jacobian_parameters: np.ndarray,
                           jacobian_inputs: np.ndarray) -> np.ndarray:
    """Sensitivities of least-squares parameters to the inputs (implicit-function theorem).

    For theta = argmin ||r(theta, x)||^2,  d(theta)/dx = -(J_theta^T J_theta)^-1 J_theta^T J_x,
    evaluated at the solution.  This is the Gauss–Newton form: it neglects the
    residual-times-curvature terms, exact for a zero-residual fit and accurate when the
    residuals are at the noise level.

    Parameters
    ----------
    jacobian_parameters : ndarray, shape (K, P)
        dr/d(theta) at the solution (K residuals, P parameters).
    jacobian_inputs : ndarray, shape (K, N)
        dr/dx at the solution (N inputs).

    Returns
    -------
    ndarray, shape (P, N)
    """
    j_theta = np.asarray(jacobian_parameters, dtype=float)
    j_x = np.asarray(jacobian_inputs, dtype=float)
    if j_theta.ndim != 2 or j_x.ndim != 2 or j_theta.shape[0] != j_x.shape[0]:
        raise ValueError(f"jacobians must be (K, P) and (K, N), got {j_theta.shape} and {j_x.shape}")
    if np.linalg.matrix_rank(j_theta) < j_theta.shape[1]:
        raise ValueError("parameter jacobian is rank deficient: the parameters are not identifiable")
    # lstsq solves J_theta * D = J_x in the least-squares sense, i.e. D = (J^T J)^-1 J^T J_x
    return -np.linalg.lstsq(j_theta, j_x, rcond=None)[0]


def evaluate_budget(*, model: MeasurementModel, sensitivities: np.ndarray | None = None,
                    method: Literal["complex-step", "central"] = "complex-step") -> Budget:
    """Uncertainty budget of ``model`` at its input estimates.

    Parameters
    ----------
    model : MeasurementModel
    sensitivities : ndarray, shape (n,), optional
        c_i in output unit per input unit; computed by ``method`` when omitted.
    method : {"complex-step", "central"}
        See :func:`sensitivity_coefficients`.

    Returns
    -------
    Budget
    """
    n = len(model.inputs)
    c = sensitivity_coefficients(model=model, method=method) if sensitivities is None \
        else np.asarray(sensitivities, dtype=float)
    if c.shape != (n,):
        raise ValueError(f"sensitivities must have shape ({n},), got {c.shape}")
    if not np.all(np.isfinite(c)):
        bad = [inp.name for inp, ci in zip(model.inputs, c) if not np.isfinite(ci)]
        raise ValueError(f"sensitivity coefficients are not finite for {bad}")
    u = np.array([inp.standard_uncertainty for inp in model.inputs])
    r = np.eye(n) if model.correlation is None else model.correlation
    cu = c * u
    variance = float(cu @ r @ cu)
    u_c = math.sqrt(max(variance, 0.0))
    share = cu * (r @ cu) / variance if variance > 0 else np.zeros(n)
    nu = np.array([inp.degrees_of_freedom for inp in model.inputs])
    estimate = float(np.real(model.evaluate()))
    rows = tuple(
        BudgetRow(
            quantity=inp.name, unit=inp.unit, description=inp.description,
            estimate=inp.estimate, standard_uncertainty=float(u[i]),
            distribution=inp.distribution, coverage_factor=inp.coverage_factor,
            uncertainty_type=inp.uncertainty_type, degrees_of_freedom=float(nu[i]),
            sensitivity=float(c[i]), contribution=float(abs(cu[i])), share=float(share[i]),
        )
        for i, inp in enumerate(model.inputs)
    )
    return Budget(
        output=model.output, output_unit=model.output_unit, estimate=estimate, rows=rows,
        correlation=r, combined_standard_uncertainty=u_c,
        effective_degrees_of_freedom=welch_satterthwaite(
            contributions=np.abs(cu), degrees_of_freedom=nu, combined_standard_uncertainty=u_c),
    )
