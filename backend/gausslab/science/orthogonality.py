"""Angle between two coil axes from scalar readings (SCIENCE §2, thesis 3.2 "Double coil").

Frame: axis A along x, axis B in the xy-plane at angle alpha from x, ambient
field of magnitude B_E at elevation delta out of that plane and azimuth gamma.
With a = S_A*I_A and b = S_B*I_B the magnetometer reads (corrected eq. 21)

    B^2 = (a + b*cos(alpha) + B_E*cos(delta)*cos(gamma))^2
        + (b*sin(alpha) + B_E*cos(delta)*sin(gamma))^2
        + (B_E*sin(delta))^2

The thesis prints the last term as (B_E*cos(delta))^2, a typo that gives large
residuals on its own PTB data.  delta and -delta are indistinguishable; |delta| is
reported.  Expanding the squares,

    B^2 - a^2 - b^2 - B_E^2 = 2*a*b*c + 2*a*p + 2*b*q,
    c = cos(alpha),  p = B_E*cos(delta)*cos(gamma),  q = B_E*cos(delta)*cos(alpha - gamma),

is linear in (c, p, q): p and q are the ambient components along the two axes.
That gives a closed-form start and a well-conditioned parametrisation even at
delta = 0 (where d(B)/d(delta) vanishes).  Fits minimise residuals in nT.

Two solvers:

* :func:`solve_orthogonality` - one data set, ``scipy.optimize.least_squares``
  (Levenberg–Marquardt, analytic Jacobian) from the closed-form start and a grid of
  starts; the lowest cost wins.  Flags a fit whose residual is far above the
  magnetometer noise as not accepted.
* :func:`solve_orthogonality_batch` - many data sets at once (Monte Carlo): Gauss–
  Newton in (c, p, q) with step halving, closed-form 3x3 solves, compiled with numba
  and parallel over trials.  A data set whose optimum lies outside |cos(delta)| <= 1
  is re-solved on the boundary delta = 0 in (alpha, gamma).  Non-converged trials
  are flagged, never dropped.

Degrees at the boundaries, radians inside.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from scipy.optimize import least_squares

from gausslab.science.gum import Budget, evaluate_budget, implicit_sensitivities
from gausslab.science.measurement import (
    Input,
    Magnetometer,
    MeasurementModel,
    Shunt,
    Voltmeter,
)

#: Default factor: a fit is not accepted when residual rms > factor * magnetometer noise.
REJECTION_FACTOR = 5.0


# -- forward model and input checks ------------------------------------------------------
def orthogonality_fields(*, currents_a, constants_nt_per_a, ambient_nt: float, angle_deg: float,
                         ambient_elevation_deg: float, ambient_azimuth_deg: float) -> np.ndarray:
    """Field magnitudes the corrected model predicts, in nT.

    Parameters
    ----------
    currents_a : array_like, shape (K, 2)
        Currents (I_A, I_B) per step in A.
    constants_nt_per_a : array_like, shape (2,)
        (S_A, S_B) in nT/A.
    ambient_nt, angle_deg, ambient_elevation_deg, ambient_azimuth_deg : float
        B_E in nT; alpha, delta, gamma in degrees.

    Returns
    -------
    ndarray, shape (K,)
    """
    i = np.asarray(currents_a, dtype=float)
    s = np.asarray(constants_nt_per_a, dtype=float)
    a, b = s[0] * i[:, 0], s[1] * i[:, 1]
    al, de, ga = np.radians([angle_deg, ambient_elevation_deg, ambient_azimuth_deg])
    return np.sqrt((a + b * np.cos(al) + ambient_nt * np.cos(de) * np.cos(ga)) ** 2
                   + (b * np.sin(al) + ambient_nt * np.cos(de) * np.sin(ga)) ** 2
                   + (ambient_nt * np.sin(de)) ** 2)


def _check_inputs(currents_a, field_nt, ambient_nt, constants_nt_per_a):
    i = np.asarray(currents_a, dtype=float)
    b = np.asarray(field_nt, dtype=float)
    s = np.asarray(constants_nt_per_a, dtype=float)
    if i.ndim != 2 or i.shape[1] != 2:
        raise ValueError(f"currents_a must have shape (K, 2), got {i.shape}")
    if b.shape != (i.shape[0],):
        raise ValueError(f"field_nt must have shape ({i.shape[0]},), got {b.shape}")
    if s.shape != (2,):
        raise ValueError(f"constants_nt_per_a must have shape (2,), got {s.shape}")
    for name, v in (("currents_a", i), ("field_nt", b), ("constants_nt_per_a", s)):
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name} contains NaN or infinite values")
    if not (math.isfinite(ambient_nt) and ambient_nt > 0):
        raise ValueError(f"ambient_nt must be finite and > 0 nT, got {ambient_nt}")
    if np.any(s <= 0):
        raise ValueError("coil constants must be > 0 nT/A")
    if np.any(b <= 0):
        raise ValueError("field_nt must be > 0 nT (a scalar magnetometer reads a magnitude)")
    excited = np.all(i != 0, axis=1)
    if i.shape[0] < 3 or np.count_nonzero(excited) < 3:
        raise ValueError("need at least 3 readings with both coils excited (use all 4 polarity "
                         f"combinations); got {np.count_nonzero(excited)}")
    # the 3 columns of the linear form (a*b, a, b) must be independent
    a, bb = s[0] * i[:, 0], s[1] * i[:, 1]
    design = np.column_stack([a * bb / ambient_nt, a, bb])
    if np.linalg.matrix_rank(design, tol=1e-9 * np.abs(design).max()) < 3:
        raise ValueError("current combinations are degenerate: alpha, delta and gamma cannot all "
                         "be determined (vary the currents of both coils independently)")
    return i, b, float(ambient_nt), s


# -- one data set: scipy least_squares, multi-start ----------------------------------------
def _angles_model(theta, a, b, e):
    """Field and Jacobian d(B)/d(alpha, delta, gamma), shape (K,) and (K, 3)."""
    al, de, ga = theta
    ca, sa, cd, sd = math.cos(al), math.sin(al), math.cos(de), math.sin(de)
    cg, cag = math.cos(ga), math.cos(al - ga)
    sag = math.sin(al - ga)
    m = a * a + b * b + e * e + 2 * a * b * ca + 2 * a * e * cd * cg + 2 * b * e * cd * cag
    root = np.sqrt(np.maximum(m, 1e-300))
    dm = np.column_stack([
        -2 * a * b * sa - 2 * b * e * cd * sag,
        -2 * a * e * sd * cg - 2 * b * e * sd * cag,
        -2 * a * e * cd * math.sin(ga) + 2 * b * e * cd * sag,
    ])
    return root, dm / (2 * root[:, None])


def _normalise(alpha: float, delta: float, gamma: float) -> tuple[float, float, float]:
    """Canonical angles: alpha in [0, pi], delta in [0, pi/2], gamma in (-pi, pi].

    Uses the symmetries of the model: (alpha, gamma) -> (-alpha, -gamma) (mirror),
    delta -> -delta, and (delta, gamma) -> (pi - delta, gamma + pi).
    """
    wrap = lambda x: math.atan2(math.sin(x), math.cos(x))
    alpha, delta, gamma = wrap(alpha), wrap(delta), wrap(gamma)
    if alpha < 0:
        alpha, gamma = -alpha, -gamma
    if abs(delta) > math.pi / 2:
        delta, gamma = math.pi - delta if delta > 0 else -math.pi - delta, gamma + math.pi
    return alpha, abs(delta), wrap(gamma)


def _linear_start(a, b, field, e):
    """Closed-form (c, p, q) by weighted linear least squares, mapped to angles."""
    w = 1.0 / (2.0 * field)
    design = np.column_stack([2 * a * b, 2 * a, 2 * b]) * w[:, None]
    c, p, q = np.linalg.lstsq(design, (field**2 - a**2 - b**2 - e**2) * w, rcond=None)[0]
    c = min(max(c, -0.999999), 0.999999)
    s = math.sqrt(1 - c * c)
    ec_sin = (q - c * p) / s
    rho = min(math.hypot(p, ec_sin), e)
    return math.acos(c), math.acos(rho / e), math.atan2(ec_sin, p)


@dataclass(frozen=True)
class OrthogonalityResult:
    """Solution of the corrected double-coil model for one data set.

    Attributes
    ----------
    angle_deg : float
        alpha, the angle between axes A and B, in [0, 180].
    ambient_elevation_deg : float
        |delta|, ambient elevation out of the plane of the two axes, in [0, 90].
    ambient_azimuth_deg : float
        gamma, ambient azimuth in that plane from axis A, in (-180, 180].
    residual_nt : ndarray, shape (K,)
        Model minus measured field per reading.
    residual_rms_nt : float
    degrees_of_freedom : int
        K - 3; zero means an exact fit whose residual cannot reveal anything.
    accepted : bool
        False when ``residual_rms_nt > rejection_factor * noise_nt``.
    rejection_reason : str or None
    noise_nt : float or None
        Standard uncertainty of one field reading used for the acceptance test.
    starts : int
        Number of starting points tried.
    """

    angle_deg: float
    ambient_elevation_deg: float
    ambient_azimuth_deg: float
    residual_nt: np.ndarray
    residual_rms_nt: float
    degrees_of_freedom: int
    accepted: bool
    rejection_reason: str | None
    noise_nt: float | None
    starts: int


def solve_orthogonality(*, currents_a, field_nt, ambient_nt: float, constants_nt_per_a,
                        noise_nt: float | None = None,
                        rejection_factor: float = REJECTION_FACTOR) -> OrthogonalityResult:
    """Angle between two coil axes from K >= 3 readings with both coils excited.

    Levenberg–Marquardt (``scipy.optimize.least_squares``, analytic Jacobian) from
    the closed-form start and a grid of 12 starts (alpha = 90 deg, delta in
    {15, 45, 75} deg, gamma in {-135, -45, 45, 135} deg); the lowest cost is kept.

    Parameters
    ----------
    currents_a : array_like, shape (K, 2)
        (I_A, I_B) per reading in A.
    field_nt : array_like, shape (K,)
        Measured field magnitudes in nT.
    ambient_nt : float
        B_E from the zero-current steps, in nT.
    constants_nt_per_a : array_like, shape (2,)
        (S_A, S_B) from the coil-constant calibration, in nT/A.
    noise_nt : float, optional
        Standard uncertainty of one field reading (ambient stability); when given, a
        fit with residual rms above ``rejection_factor * noise_nt`` is flagged
        ``accepted=False`` with the reason (the data do not fit the model: wrong
        constants, ambient or current signs, or a disturbed ambient).
    rejection_factor : float

    Returns
    -------
    OrthogonalityResult

    Raises
    ------
    ValueError
        Malformed input (shapes, NaN, non-positive fields or constants, fewer than 3
        excited readings, degenerate current combinations).
    """
    i, field, e, s = _check_inputs(currents_a, field_nt, ambient_nt, constants_nt_per_a)
    a, b = s[0] * i[:, 0], s[1] * i[:, 1]

    def residual(theta):
        return _angles_model(theta, a, b, e)[0] - field

    def jacobian(theta):
        return _angles_model(theta, a, b, e)[1]

    starts = [_linear_start(a, b, field, e)]
    starts += [(math.pi / 2, math.radians(d), math.radians(g))
               for d in (15, 45, 75) for g in (-135, -45, 45, 135)]
    best = None
    for x0 in starts:
        fit = least_squares(residual, x0, jac=jacobian, method="lm", xtol=1e-14, ftol=1e-14)
        if best is None or fit.cost < best.cost:
            best = fit
    alpha, delta, gamma = _normalise(*best.x)
    res = residual(best.x)
    rms = float(np.sqrt(np.mean(res**2)))
    accepted, reason = True, None
    if noise_nt is not None:
        if not noise_nt > 0:
            raise ValueError(f"noise_nt must be > 0 nT, got {noise_nt}")
        if rms > rejection_factor * noise_nt:
            accepted = False
            reason = (f"residual rms {rms:.3g} nT is more than {rejection_factor:g} x the "
                      f"magnetometer noise {noise_nt:.3g} nT: the readings do not fit the model "
                      "(check coil constants, ambient field, current signs, ambient stability)")
    return OrthogonalityResult(
        angle_deg=math.degrees(alpha), ambient_elevation_deg=math.degrees(delta),
        ambient_azimuth_deg=math.degrees(gamma), residual_nt=res, residual_rms_nt=rms,
        degrees_of_freedom=int(i.shape[0] - 3), accepted=accepted, rejection_reason=reason,
        noise_nt=noise_nt, starts=len(starts))


# -- many data sets: batched Gauss–Newton (numba) ------------------------------------------
STATUS_INTERIOR, STATUS_BOUNDARY, STATUS_FAILED = 0, 1, -1


@numba.njit(cache=True)
def _solve3(a00, a01, a02, a11, a12, a22, b0, b1, b2):
    """Symmetric 3x3 solve by cofactors; returns (x0, x1, x2, ok)."""
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    if not abs(det) > 1e-13 * a00 * a11 * a22:
        return 0.0, 0.0, 0.0, False
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    return ((c00 * b0 + c01 * b1 + c02 * b2) / det, (c01 * b0 + c11 * b1 + c12 * b2) / det,
            (c02 * b0 + c12 * b1 + c22 * b2) / det, True)


@numba.njit(cache=True)
def _interior_pass(ia, ib, f, e, sa, sb, t0, t1, t2):
    """Cost and Gauss–Newton normal equations at theta = (E*c, p, q).

    Parametrised with E*c so all three parameters are in nT and J^T J is well scaled.
    Returns (cost, ok, N00, N01, N02, N11, N12, N22, g0, g1, g2); ok is False when a
    model B^2 <= 0.
    """
    cost = s00 = s01 = s02 = s11 = s12 = s22 = g0 = g1 = g2 = 0.0
    inv_e = 1.0 / e
    c = t0 * inv_e
    for k in range(f.size):
        a, b = sa * ia[k], sb * ib[k]
        m = a * a + b * b + e * e + 2.0 * (a * b * c + a * t1 + b * t2)
        if not m > 0.0:
            return np.inf, False, s00, s01, s02, s11, s12, s22, g0, g1, g2
        root = math.sqrt(m)
        r = root - f[k]
        inv_root = 1.0 / root
        x1, x2 = a * inv_root, b * inv_root
        x0 = x1 * b * inv_e
        cost += r * r
        s00 += x0 * x0
        s01 += x0 * x1
        s02 += x0 * x2
        s11 += x1 * x1
        s12 += x1 * x2
        s22 += x2 * x2
        g0 += x0 * r
        g1 += x1 * r
        g2 += x2 * r
    return cost, True, s00, s01, s02, s11, s12, s22, g0, g1, g2


@numba.njit(cache=True)
def _boundary_pass(ia, ib, f, e, sa, sb, al, ga):
    """Cost and 2x2 normal equations on delta = 0 for (alpha, gamma)."""
    ca, sn = math.cos(al), math.sin(al)
    cg, sg = math.cos(ga), math.sin(ga)
    cag, sag = math.cos(al - ga), math.sin(al - ga)
    cost = h00 = h01 = h11 = g0 = g1 = 0.0
    for k in range(f.size):
        a, b = sa * ia[k], sb * ib[k]
        m = a * a + b * b + e * e + 2.0 * (a * b * ca + a * e * cg + b * e * cag)
        root = math.sqrt(max(m, 1e-300))
        r = root - f[k]
        inv_root = 1.0 / root
        j0 = (-a * b * sn - b * e * sag) * inv_root
        j1 = (-a * e * sg + b * e * sag) * inv_root
        cost += r * r
        h00 += j0 * j0
        h01 += j0 * j1
        h11 += j1 * j1
        g0 += j0 * r
        g1 += j1 * r
    return cost, h00, h01, h11, g0, g1


@numba.njit(cache=True)
def _solve_one(ia, ib, f, e, sa, sb, max_iter, tol):
    """One data set (K readings).  Returns (alpha, |delta|, gamma, rms, status, iterations)."""
    n = f.size
    # closed-form start: weighted linear least squares in theta = (E*c, p, q)
    s00 = s01 = s02 = s11 = s12 = s22 = g0 = g1 = g2 = 0.0
    inv_e = 1.0 / e
    for k in range(n):
        a, b = sa * ia[k], sb * ib[k]
        w = 1.0 / f[k]
        x1, x2 = a * w, b * w
        x0 = x1 * b * inv_e
        y = 0.5 * (f[k] * f[k] - a * a - b * b - e * e) * w
        s00 += x0 * x0
        s01 += x0 * x1
        s02 += x0 * x2
        s11 += x1 * x1
        s12 += x1 * x2
        s22 += x2 * x2
        g0 += x0 * y
        g1 += x1 * y
        g2 += x2 * y
    t0, t1, t2, ok = _solve3(s00, s01, s02, s11, s12, s22, g0, g1, g2)
    if not ok:
        return np.nan, np.nan, np.nan, np.nan, STATUS_FAILED, 0
    cost, ok, s00, s01, s02, s11, s12, s22, g0, g1, g2 = _interior_pass(
        ia, ib, f, e, sa, sb, t0, t1, t2)
    converged = False
    it = 0
    # Gauss–Newton on the nT residuals; a rejected step is halved
    while ok and it < max_iter:
        it += 1
        d0, d1, d2, solvable = _solve3(s00, s01, s02, s11, s12, s22, g0, g1, g2)
        if not solvable:
            break
        if abs(d0) + abs(d1) + abs(d2) <= tol * e:
            # the next step is negligible: converged without evaluating it
            t0, t1, t2 = t0 - d0, t1 - d1, t2 - d2
            converged = True
            break
        step = 1.0
        accepted = False
        for _ in range(40):
            trial = _interior_pass(ia, ib, f, e, sa, sb, t0 - step * d0, t1 - step * d1,
                                   t2 - step * d2)
            if trial[1] and trial[0] <= cost:
                accepted = True
                break
            step *= 0.5
        if not accepted:  # no decrease along the Gauss–Newton step: at the minimum
            converged = True
            break
        t0, t1, t2 = t0 - step * d0, t1 - step * d1, t2 - step * d2
        stalled = trial[0] >= cost * (1.0 - 1e-12)
        cost, ok, s00, s01, s02, s11, s12, s22, g0, g1, g2 = trial
        if stalled and abs(d0) + abs(d1) + abs(d2) <= 1e-6 * e:
            converged = True  # at the rounding floor of the cost
            break
    c = t0 / e
    if not converged or not (-1.0 < c < 1.0):
        return np.nan, np.nan, np.nan, np.nan, STATUS_FAILED, it
    alpha = math.acos(c)
    ec_sin = (t2 - c * t1) / math.sqrt(1.0 - c * c)
    rho = math.hypot(t1, ec_sin)
    gamma = math.atan2(ec_sin, t1)
    if rho <= e:
        return alpha, math.acos(rho / e), gamma, math.sqrt(cost / n), STATUS_INTERIOR, it
    # the optimum needs |cos(delta)| > 1: solve on the boundary delta = 0 in (alpha, gamma)
    cost, h00, h01, h11, g0, g1 = _boundary_pass(ia, ib, f, e, sa, sb, alpha, gamma)
    converged = False
    while it < 2 * max_iter:
        it += 1
        det = h00 * h11 - h01 * h01
        if not det > 1e-13 * h00 * h11:
            break
        d0, d1 = (h11 * g0 - h01 * g1) / det, (h00 * g1 - h01 * g0) / det
        if abs(d0) + abs(d1) <= tol:
            alpha, gamma = alpha - d0, gamma - d1
            converged = True
            break
        step = 1.0
        accepted = False
        for _ in range(40):
            candidate = _boundary_pass(ia, ib, f, e, sa, sb, alpha - step * d0, gamma - step * d1)
            if candidate[0] <= cost:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            converged = True
            break
        alpha, gamma = alpha - step * d0, gamma - step * d1
        stalled = candidate[0] >= cost * (1.0 - 1e-12)
        cost, h00, h01, h11, g0, g1 = candidate
        if stalled and abs(d0) + abs(d1) <= 1e-6:
            converged = True
            break
    if not converged:
        return np.nan, np.nan, np.nan, np.nan, STATUS_FAILED, it
    alpha = math.atan2(math.sin(alpha), math.cos(alpha))
    gamma = math.atan2(math.sin(gamma), math.cos(gamma))
    if alpha < 0:
        alpha, gamma = -alpha, -gamma
    return alpha, 0.0, gamma, math.sqrt(cost / n), STATUS_BOUNDARY, it


@numba.njit(cache=True)
def _solve_trial(t, ia, ib, f, e, sa, sb, max_iter, tol, out_angles, out_rms, out_status, out_iter):
    # trial-last layout (K, M): each reading is one contiguous row, as sampled
    al, de, ga, rms, status, it = _solve_one(ia[:, t], ib[:, t], f[:, t], e[t], sa[t], sb[t],
                                             max_iter, tol)
    out_angles[0, t], out_angles[1, t], out_angles[2, t] = al, de, ga
    out_rms[t], out_status[t], out_iter[t] = rms, status, it


@numba.njit(cache=True, parallel=True)
def _kernel_parallel(ia, ib, f, e, sa, sb, max_iter, tol, out_angles, out_rms, out_status,
                     out_iter):
    for t in numba.prange(f.shape[1]):
        _solve_trial(t, ia, ib, f, e, sa, sb, max_iter, tol, out_angles, out_rms, out_status,
                     out_iter)


@numba.njit(cache=True)
def _kernel_serial(ia, ib, f, e, sa, sb, max_iter, tol, out_angles, out_rms, out_status,
                   out_iter):
    # small batches: no thread start-up
    for t in range(f.shape[1]):
        _solve_trial(t, ia, ib, f, e, sa, sb, max_iter, tol, out_angles, out_rms, out_status,
                     out_iter)


#: Batches smaller than this run on the calling thread (thread start-up would dominate).
PARALLEL_MIN_TRIALS = 5_000


class BatchResult(NamedTuple):
    """Solutions of M data sets; NaN where ``status == -1`` (not converged).

    angle_deg, ambient_elevation_deg, ambient_azimuth_deg, residual_rms_nt : ndarray (M,)
    status : ndarray of int8, (M,)
        0 interior optimum, 1 optimum on the boundary delta = 0, -1 not converged.
    iterations : ndarray of int32, (M,)
    """

    angle_deg: np.ndarray
    ambient_elevation_deg: np.ndarray
    ambient_azimuth_deg: np.ndarray
    residual_rms_nt: np.ndarray
    status: np.ndarray
    iterations: np.ndarray

    @property
    def failed(self) -> int:
        return int(np.count_nonzero(self.status == STATUS_FAILED))


def _solve_columns(*, current_a_a, current_b_a, field_nt, ambient_nt, constant_a, constant_b,
                   max_iter: int = 30, tol: float = 1e-10) -> BatchResult:
    """Batched solve in trial-last layout: readings (K, M), per-trial scalars (M,)."""
    f = np.ascontiguousarray(field_nt, dtype=float)
    k, m = f.shape
    as_rows = lambda x: np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (k, m)))
    as_trials = lambda x: np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (m,)))
    angles = np.empty((3, m))
    rms = np.empty(m)
    status = np.empty(m, dtype=np.int8)
    iterations = np.empty(m, dtype=np.int32)
    kernel = _kernel_parallel if m >= PARALLEL_MIN_TRIALS else _kernel_serial
    kernel(as_rows(current_a_a), as_rows(current_b_a), f, as_trials(ambient_nt),
           as_trials(constant_a), as_trials(constant_b), max_iter, tol, angles, rms, status,
           iterations)
    deg = np.degrees(angles)
    return BatchResult(deg[0], deg[1], deg[2], rms, status, iterations)


def solve_orthogonality_batch(*, currents_a, field_nt, ambient_nt, constants_nt_per_a,
                              max_iter: int = 30, tol: float = 1e-10) -> BatchResult:
    """Solve M data sets of K readings at once (Monte Carlo trials).

    Parameters
    ----------
    currents_a : array_like, shape (M, K, 2)
    field_nt : array_like, shape (M, K)
    ambient_nt : array_like, shape (M,) or scalar
    constants_nt_per_a : array_like, shape (M, 2) or (2,)
    max_iter : int
        Gauss–Newton iterations per phase.
    tol : float
        Converged when the next Gauss–Newton step is below ``tol`` (relative to B_E for
        (E*c, p, q): 1e-10 resolves alpha to ~1e-8 deg; in rad on the boundary), or when
        a small step no longer lowers the cost (rounding floor).

    Returns
    -------
    BatchResult
    """
    i = np.asarray(currents_a, dtype=float)
    f = np.asarray(field_nt, dtype=float)
    if f.ndim != 2 or i.shape != f.shape + (2,):
        raise ValueError(f"currents_a must have shape (M, K, 2) and field_nt (M, K), got "
                         f"{i.shape} and {f.shape}")
    s = np.broadcast_to(np.asarray(constants_nt_per_a, dtype=float), (f.shape[0], 2))
    return _solve_columns(current_a_a=i[..., 0].T, current_b_a=i[..., 1].T, field_nt=f.T,
                          ambient_nt=ambient_nt, constant_a=s[:, 0], constant_b=s[:, 1],
                          max_iter=max_iter, tol=tol)


# -- measurement models for GUM and Monte Carlo --------------------------------------------
class Physical(NamedTuple):
    """Physical quantities of an orthogonality data set, trial-last: readings (K, ...)."""

    current_a_a: np.ndarray   # (K, ...) coil A
    current_b_a: np.ndarray   # (K, ...) coil B
    field_nt: np.ndarray      # (K, ...)
    ambient_nt: np.ndarray    # (...)
    constant_a: np.ndarray    # (...) nT/A
    constant_b: np.ndarray    # (...) nT/A


@dataclass(frozen=True)
class SolvedAngle:
    """Model function: inputs -> physical quantities (``to_physical``) -> batched solve -> alpha.

    Returns alpha in degrees, NaN for a trial whose solve did not converge.
    """

    to_physical: Callable[[Mapping[str, np.ndarray]], Physical]

    def __call__(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        ph = self.to_physical(values)
        shape = np.shape(ph.ambient_nt)
        k = ph.field_nt.shape[0]
        flat = lambda x: np.reshape(x, (k, -1))
        res = _solve_columns(current_a_a=flat(ph.current_a_a), current_b_a=flat(ph.current_b_a),
                             field_nt=flat(ph.field_nt), ambient_nt=np.ravel(ph.ambient_nt),
                             constant_a=np.ravel(ph.constant_a), constant_b=np.ravel(ph.constant_b))
        return res.angle_deg.reshape(shape)


def _rows(values: Mapping[str, np.ndarray], names: list[str]) -> np.ndarray:
    return np.stack([np.asarray(values[n]) for n in names], axis=0)


def orthogonality_model(*, currents_a, field_nt, ambient_nt: float, constants_nt_per_a,
                        current_u_a: float, field_u_nt: float, ambient_u_nt: float,
                        constants_u_nt_per_a) -> MeasurementModel:
    """Model of alpha with independent normal inputs given by standard uncertainties.

    The calculator's model: every current, field, the ambient and both constants are
    inputs (``I_A0, I_B0, ..., B0, ..., B_E, S_A, S_B``).  Prefer
    :func:`orthogonality_chain_model` when the instruments are known.

    Parameters
    ----------
    currents_a : array_like, shape (K, 2)
    field_nt : array_like, shape (K,)
    ambient_nt : float
    constants_nt_per_a : array_like, shape (2,)
    current_u_a, field_u_nt, ambient_u_nt : float
        Standard uncertainty of each current reading (A), field reading and ambient (nT).
    constants_u_nt_per_a : array_like, shape (2,)

    Returns
    -------
    MeasurementModel
        Output ``alpha`` in deg; its function is a :class:`SolvedAngle`.
    """
    i, f, e, s = _check_inputs(currents_a, field_nt, ambient_nt, constants_nt_per_a)
    us = np.asarray(constants_u_nt_per_a, dtype=float)
    k = f.size
    inputs: list[Input] = []
    for j in range(k):
        for axis, col in (("A", 0), ("B", 1)):
            inputs.append(Input.normal(f"I_{axis}{j}", i[j, col], standard_uncertainty=current_u_a,
                                       unit="A", description=f"current in coil {axis}, reading {j}"))
    inputs += [Input.normal(f"B{j}", f[j], standard_uncertainty=field_u_nt, unit="nT",
                            description=f"field, reading {j}") for j in range(k)]
    inputs += [Input.normal("B_E", e, standard_uncertainty=ambient_u_nt, unit="nT",
                            description="ambient field (zero steps)"),
               Input.normal("S_A", s[0], standard_uncertainty=us[0], unit="nT/A",
                            description="coil constant of axis A"),
               Input.normal("S_B", s[1], standard_uncertainty=us[1], unit="nT/A",
                            description="coil constant of axis B")]
    names_a = [f"I_A{j}" for j in range(k)]
    names_b = [f"I_B{j}" for j in range(k)]
    names_f = [f"B{j}" for j in range(k)]

    def to_physical(v: Mapping[str, np.ndarray]) -> Physical:
        return Physical(_rows(v, names_a), _rows(v, names_b), _rows(v, names_f),
                        np.asarray(v["B_E"]), np.asarray(v["S_A"]), np.asarray(v["S_B"]))

    return MeasurementModel("alpha", "deg", tuple(inputs), SolvedAngle(to_physical))


def orthogonality_chain_model(*, voltages_v, shunts: tuple[Shunt, Shunt],
                              voltmeters: tuple[Voltmeter, Voltmeter], field_nt, ambient_nt: float,
                              magnetometer: Magnetometer, constants_nt_per_a,
                              constants_u_nt_per_a) -> MeasurementModel:
    """Model of alpha at the measurement chain (SCIENCE §2, §6).

    Inputs: voltmeter readings ``V_A0, V_B0, ...`` over each coil's shunt (rectangular,
    +-voltmeter spec; I = V/R), shunts ``R_A``, ``R_B`` (certificate, normal; one input
    each, shared by all readings of that coil), fields ``B0..`` and ambient ``B_E``
    (rectangular, +-ambient stability), the magnetometer offset ``B_offset`` shared by
    all field readings (rectangular, +-accuracy), constants ``S_A``, ``S_B`` (normal).

    Parameters
    ----------
    voltages_v : array_like, shape (K, 2)
        (V_A, V_B) per reading in V.
    shunts, voltmeters : pair
        Instruments of coil A and coil B.
    field_nt : array_like, shape (K,)
    ambient_nt : float
    magnetometer : Magnetometer
    constants_nt_per_a, constants_u_nt_per_a : array_like, shape (2,)
        Coil constants and their standard uncertainties.

    Returns
    -------
    MeasurementModel
        Output ``alpha`` in deg; its function is a :class:`SolvedAngle`.
    """
    v = np.asarray(voltages_v, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2:
        raise ValueError(f"voltages_v must have shape (K, 2), got {v.shape}")
    r = np.array([shunts[0].resistance_ohm, shunts[1].resistance_ohm])
    _, f, e, s = _check_inputs(v / r, field_nt, ambient_nt, constants_nt_per_a)
    us = np.asarray(constants_u_nt_per_a, dtype=float)
    k = f.size
    stab = magnetometer.ambient_stability_nt
    inputs: list[Input] = []
    for j in range(k):
        for axis, col in (("A", 0), ("B", 1)):
            inputs.append(Input.rectangular(
                f"V_{axis}{j}", v[j, col], half_width=voltmeters[col].half_width_v(v[j, col]),
                unit="V", description=f"voltmeter over shunt {axis}, reading {j}"))
    for axis, col in (("A", 0), ("B", 1)):
        inputs.append(Input.normal(f"R_{axis}", r[col],
                                   expanded_uncertainty=shunts[col].expanded_uncertainty_ohm,
                                   k=shunts[col].coverage_factor, unit="ohm",
                                   description=f"shunt of coil {axis} (certificate)"))
    inputs += [Input.rectangular(f"B{j}", f[j], half_width=stab, unit="nT",
                                 description=f"field, reading {j} (ambient stability)")
               for j in range(k)]
    inputs += [
        Input.rectangular("B_E", e, half_width=stab, unit="nT",
                          description="ambient field, zero steps (ambient stability)"),
        Input.rectangular("B_offset", 0.0, half_width=magnetometer.accuracy_nt, unit="nT",
                          description="magnetometer offset common to all readings (accuracy)"),
        Input.normal("S_A", s[0], standard_uncertainty=us[0], unit="nT/A",
                     description="coil constant of axis A"),
        Input.normal("S_B", s[1], standard_uncertainty=us[1], unit="nT/A",
                     description="coil constant of axis B"),
    ]
    names_a = [f"V_A{j}" for j in range(k)]
    names_b = [f"V_B{j}" for j in range(k)]
    names_f = [f"B{j}" for j in range(k)]

    def to_physical(x: Mapping[str, np.ndarray]) -> Physical:
        offset = np.asarray(x["B_offset"])
        return Physical(_rows(x, names_a) / x["R_A"], _rows(x, names_b) / x["R_B"],
                        _rows(x, names_f) + offset, np.asarray(x["B_E"]) + offset,
                        np.asarray(x["S_A"]), np.asarray(x["S_B"]))

    return MeasurementModel("alpha", "deg", tuple(inputs), SolvedAngle(to_physical))


def physical_sensitivities(*, currents_a, field_nt, ambient_nt: float,
                           constants_nt_per_a) -> np.ndarray:
    """d(alpha)/d(physical inputs) in deg per unit, by the implicit-function theorem.

    Physical inputs in order: I_A (K), I_B (K), B (K), B_E, S_A, S_B (A, nT, nT/A).
    At an interior optimum the fit parameters are (c, p, q) with alpha = arccos(c);
    on the boundary delta = 0 they are (alpha, gamma).

    Returns
    -------
    ndarray, shape (3K + 3,)
    """
    i, f, e, s = _check_inputs(currents_a, field_nt, ambient_nt, constants_nt_per_a)
    k = f.size
    sol = solve_orthogonality_batch(currents_a=i[None], field_nt=f[None], ambient_nt=[e],
                                    constants_nt_per_a=s[None])
    if sol.status[0] == STATUS_FAILED:
        raise ValueError("the orthogonality fit did not converge at the estimates")
    al, de, ga = np.radians([sol.angle_deg[0], sol.ambient_elevation_deg[0],
                             sol.ambient_azimuth_deg[0]])
    a, b = s[0] * i[:, 0], s[1] * i[:, 1]
    ca, cd = math.cos(al), math.cos(de)
    p, q = e * cd * math.cos(ga), e * cd * math.cos(al - ga)
    if sol.status[0] == STATUS_INTERIOR:
        m = a * a + b * b + e * e + 2 * (a * b * ca + a * p + b * q)
        root = np.sqrt(m)
        j_theta = np.column_stack([a * b, a, b]) / root[:, None]  # theta = (c, p, q)
        dm_da, dm_db, dm_de = 2 * a + 2 * b * ca + 2 * p, 2 * b + 2 * a * ca + 2 * q, 2 * e
    else:
        m = a * a + b * b + e * e + 2 * (a * b * ca + a * e * math.cos(ga) + b * e * math.cos(al - ga))
        root = np.sqrt(m)
        j_theta = np.column_stack([-a * b * math.sin(al) - b * e * math.sin(al - ga),
                                   -a * e * math.sin(ga) + b * e * math.sin(al - ga)]) / root[:, None]
        dm_da = 2 * a + 2 * b * ca + 2 * e * math.cos(ga)
        dm_db = 2 * b + 2 * a * ca + 2 * e * math.cos(al - ga)
        dm_de = 2 * e + 2 * a * math.cos(ga) + 2 * b * math.cos(al - ga)
    j_x = np.zeros((k, 3 * k + 3))
    rows = np.arange(k)
    j_x[rows, rows] = dm_da * s[0] / (2 * root)
    j_x[rows, k + rows] = dm_db * s[1] / (2 * root)
    j_x[rows, 2 * k + rows] = -1.0
    j_x[:, 3 * k] = dm_de / (2 * root)
    j_x[:, 3 * k + 1] = dm_da * i[:, 0] / (2 * root)
    j_x[:, 3 * k + 2] = dm_db * i[:, 1] / (2 * root)
    d_theta = implicit_sensitivities(jacobian_parameters=j_theta, jacobian_inputs=j_x)
    if sol.status[0] == STATUS_INTERIOR:
        d_alpha = -d_theta[0] / math.sin(al)  # alpha = arccos(c)
    else:
        d_alpha = d_theta[0]
    return np.degrees(d_alpha)


def orthogonality_budget(*, model: MeasurementModel) -> Budget:
    """GUM budget of alpha for a model from :func:`orthogonality_model` or
    :func:`orthogonality_chain_model`.

    Sensitivities: d(alpha)/d(physical) by the implicit-function theorem at the
    solution, times d(physical)/d(inputs) by complex-step differentiation of the
    model's input-to-physical map.  Validate with Monte Carlo (the model is
    non-linear and the solve iterative).
    """
    if not isinstance(model.function, SolvedAngle):
        raise TypeError("model must come from orthogonality_model or orthogonality_chain_model")
    n = len(model.inputs)
    x = np.array([inp.estimate for inp in model.inputs])
    h = 1e-20 * np.maximum(1.0, np.abs(x))
    eye = np.eye(n)
    ph = model.function.to_physical({inp.name: x[j] + 1j * h[j] * eye[j]
                                     for j, inp in enumerate(model.inputs)})
    k = ph.field_nt.shape[0]
    flat = np.concatenate([np.broadcast_to(q, (k, n)) if np.ndim(q) == 2 else np.broadcast_to(q, (1, n))
                           for q in ph])  # (3K+3, n): I_A, I_B, B, B_E, S_A, S_B
    d_phys_dx = flat.imag.T / h[:, None]
    at = flat.real[:, 0]
    d_alpha = physical_sensitivities(
        currents_a=np.column_stack([at[:k], at[k:2 * k]]), field_nt=at[2 * k:3 * k],
        ambient_nt=float(at[3 * k]), constants_nt_per_a=at[3 * k + 1:])
    return evaluate_budget(model=model, sensitivities=d_phys_dx @ d_alpha)
