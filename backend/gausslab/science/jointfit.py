"""Joint scalar fit of a tri-axial coil system (SCIENCE.md §3).

A scalar magnetometer at the centre of the coil system reads

    B = | S_x·I_x·e_x + S_y·I_y·e_y + S_z·I_z·e_z + B_E |

with the coil axes expressed in the *coil frame*

    e_x = (1, 0, 0)
    e_y = (cos α_xy, sin α_xy, 0)
    e_z = (cos α_xz, q, √(1 − cos² α_xz − q²)),   q = (cos α_yz − cos α_xy·cos α_xz) / sin α_xy

so that e_i·e_j = cos α_ij. The frame fixes the three rotational degrees of
freedom that scalar data cannot see; the positive root for e_z fixes the
reflection (the axes are taken as a right-handed triad — scalar data cannot
tell a left-handed wiring apart, so that is a convention, not a result).

The ambient field is a constant **3-vector B_E in the coil frame** (nT). This
choice is identifiable: the data determine the Gram matrix AᵀA of the scaled
axes (3 constants, 3 angles), Aᵀ·B_E (3 numbers, hence B_E once A is known)
and |B_E|² (redundant), i.e. exactly 9 parameters. A known variation of the
ambient magnitude ΔB(t) (interpolated zero-current steps minus their mean, or a
remote reference) can be supplied; the model then uses
B_E(t) = B_E·(1 + ΔB(t)/|B_E|), keeping the direction fixed.

Parameter vector at the boundary (order of ``covariance``)::

    S_x, S_y, S_z          nT/A
    α_xy, α_xz, α_yz       degrees
    B_E,x, B_E,y, B_E,z    nT

Inside, angles are radians.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

__all__ = [
    "PARAMETER_NAMES",
    "JointFitResult",
    "coil_axes",
    "coil_field_nt",
    "fit_coil_system",
    "scalar_model",
]

PARAMETER_NAMES: tuple[str, ...] = (
    "constant_x_nt_per_a",
    "constant_y_nt_per_a",
    "constant_z_nt_per_a",
    "angle_xy_deg",
    "angle_xz_deg",
    "angle_yz_deg",
    "ambient_x_nt",
    "ambient_y_nt",
    "ambient_z_nt",
)

_DEG = np.pi / 180.0
# Multiplies parameter columns (nT/A, rad, nT) to give reporting units (nT/A, deg, nT).
_TO_REPORT = np.array([1.0, 1.0, 1.0, 1 / _DEG, 1 / _DEG, 1 / _DEG, 1.0, 1.0, 1.0])


def _axes_rad(angles_rad: np.ndarray, *, with_derivatives: bool = False):
    """Unit vectors (rows e_x, e_y, e_z) and, optionally, d e_i / d α_k.

    Returns ``axes`` (3, 3) and ``d_axes`` (3 angles, 3 axes, 3 components).
    """
    a_xy, a_xz, a_yz = angles_rad
    c12, s12 = np.cos(a_xy), np.sin(a_xy)
    c13, s13 = np.cos(a_xz), np.sin(a_xz)
    c23, s23 = np.cos(a_yz), np.sin(a_yz)
    if s12 <= 0.0:
        raise ValueError("angle_xy must lie strictly between 0 and 180 degrees")
    q = (c23 - c12 * c13) / s12
    w2 = 1.0 - c13**2 - q**2
    if not w2 > 0.0:
        # The Gram matrix of the three angles is not positive definite.
        raise ValueError(
            "coil angles (xy, xz, yz) = "
            f"{np.degrees(angles_rad).round(6).tolist()} deg do not describe three "
            "non-coplanar unit vectors"
        )
    w = np.sqrt(w2)
    axes = np.array([[1.0, 0.0, 0.0], [c12, s12, 0.0], [c13, q, w]])
    if not with_derivatives:
        return axes
    dq = np.array([(c13 - c12 * c23) / s12**2, s13 * c12 / s12, -s23 / s12])
    dx = np.array([0.0, -s13, 0.0])  # d cos α_xz
    dw = -(c13 * dx + q * dq) / w
    d_axes = np.zeros((3, 3, 3))
    d_axes[0, 1] = (-s12, c12, 0.0)
    d_axes[:, 2, 0] = dx
    d_axes[:, 2, 1] = dq
    d_axes[:, 2, 2] = dw
    return axes, d_axes


def coil_axes(*, angles_deg) -> np.ndarray:
    """Unit vectors of the coil axes in the coil frame.

    Parameters
    ----------
    angles_deg : array_like, shape (3,)
        Angles between the axes (α_xy, α_xz, α_yz) in degrees.

    Returns
    -------
    ndarray, shape (3, 3)
        Rows e_x, e_y, e_z (dimensionless), with e_i·e_j = cos α_ij.

    Raises
    ------
    ValueError
        If the angles do not describe three non-coplanar directions.
    """
    angles = np.asarray(angles_deg, dtype=float)
    if angles.shape != (3,):
        raise ValueError(f"angles_deg must have shape (3,), got {angles.shape}")
    return _axes_rad(np.radians(angles))


def coil_field_nt(*, current_a, constants_nt_per_a, angles_deg) -> np.ndarray:
    """Field of the coil system at its centre, B = Σ S_i·I_i·e_i.

    Parameters
    ----------
    current_a : array_like, shape (..., 3)
        Currents in the x, y, z coils in A.
    constants_nt_per_a : array_like, shape (3,)
        Coil constants S_x, S_y, S_z in nT/A.
    angles_deg : array_like, shape (3,)
        Angles between the axes (α_xy, α_xz, α_yz) in degrees.

    Returns
    -------
    ndarray, shape (..., 3)
        Field vector in the coil frame in nT.
    """
    current = np.asarray(current_a, dtype=float)
    constants = np.asarray(constants_nt_per_a, dtype=float)
    if current.shape[-1:] != (3,):
        raise ValueError(f"current_a must have a last axis of length 3, got {current.shape}")
    if constants.shape != (3,):
        raise ValueError(f"constants_nt_per_a must have shape (3,), got {constants.shape}")
    return (current * constants) @ coil_axes(angles_deg=angles_deg)


def _model(x: np.ndarray, current: np.ndarray, delta: np.ndarray | None, *, jac: bool):
    """Field magnitude (nT) and Jacobian in internal units (nT/A, rad, nT)."""
    s, ang, b = x[:3], x[3:6], x[6:]
    axes, d_axes = _axes_rad(ang, with_derivatives=True)
    si = current * s  # (n, 3): S_i·I_i
    b_mag = np.linalg.norm(b)
    if delta is None:
        ambient = np.broadcast_to(b, si.shape)
    else:
        ambient = b * (1.0 + delta / b_mag)[:, None]
    v = si @ axes + ambient
    field = np.linalg.norm(v, axis=1)
    if not jac:
        return field, None
    u = v / field[:, None]
    proj = u @ axes.T  # (n, 3): u·e_i
    j = np.empty((len(field), 9))
    j[:, :3] = proj * current
    # d|v|/dα_k = Σ_i S_i I_i u·(d e_i/dα_k)
    j[:, 3:6] = np.einsum("ni,kic,nc->nk", si, d_axes, u)
    if delta is None:
        j[:, 6:] = u
    else:
        bhat = b / b_mag
        ub = u @ bhat
        j[:, 6:] = u * (1.0 + delta / b_mag)[:, None] - (delta * ub / b_mag)[:, None] * bhat
    return field, j


def scalar_model(*, parameters, current_a, ambient_delta_nt=None):
    """Field magnitude read by the scalar magnetometer, and its Jacobian.

    Parameters
    ----------
    parameters : array_like, shape (9,)
        (S_x, S_y, S_z) in nT/A, (α_xy, α_xz, α_yz) in degrees, B_E in nT
        (order of :data:`PARAMETER_NAMES`).
    current_a : array_like, shape (n, 3)
        Coil currents in A.
    ambient_delta_nt : array_like, shape (n,), optional
        Known variation of the ambient magnitude in nT.

    Returns
    -------
    field_nt : ndarray, shape (n,)
        Modelled |B| in nT.
    jacobian : ndarray, shape (n, 9)
        ∂|B|/∂parameter in nT per (nT/A), nT per degree and nT per nT — the
        sensitivity coefficients for GUM propagation.
    """
    x = np.asarray(parameters, dtype=float).copy()
    if x.shape != (9,):
        raise ValueError(f"parameters must have shape (9,), got {x.shape}")
    current, delta = _check_data(current_a, None, ambient_delta_nt)
    x[3:6] *= _DEG
    field, j = _model(x, current, delta, jac=True)
    return field, j / _TO_REPORT


@dataclass(frozen=True)
class JointFitResult:
    """Result of :func:`fit_coil_system`.

    Attributes
    ----------
    constants_nt_per_a : ndarray, shape (3,)
        Coil constants S_x, S_y, S_z in nT/A.
    angles_deg : ndarray, shape (3,)
        Angles between the coil axes (α_xy, α_xz, α_yz) in degrees.
    ambient_nt : ndarray, shape (3,)
        Ambient field vector in the coil frame in nT (mean over the record
        when ``ambient_delta_nt`` was given).
    covariance : ndarray, shape (9, 9)
        Covariance of the parameters in the order of :data:`PARAMETER_NAMES`,
        units (nT/A)², deg², nT² and their products. Scaled by the residual
        variance unless ``absolute_sigma`` was set (JCGM 102, linearised).
    correlation : ndarray, shape (9, 9)
        Correlation matrix of the parameters.
    residual_nt : ndarray, shape (n,)
        Measured minus modelled field in nT.
    residual_rms_nt : float
        Root-mean-square residual in nT.
    dof : int
        Degrees of freedom n − 9.
    success : bool
        Whether the optimiser reported convergence.
    message : str
        Optimiser message.
    nfev : int
        Number of model evaluations.
    """

    constants_nt_per_a: np.ndarray
    angles_deg: np.ndarray
    ambient_nt: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    residual_nt: np.ndarray
    residual_rms_nt: float
    dof: int
    success: bool
    message: str
    nfev: int
    parameter_names: tuple[str, ...] = PARAMETER_NAMES

    @property
    def parameters(self) -> np.ndarray:
        """All 9 parameters in reporting units (order of :data:`PARAMETER_NAMES`)."""
        return np.concatenate([self.constants_nt_per_a, self.angles_deg, self.ambient_nt])

    @property
    def standard_uncertainty(self) -> np.ndarray:
        """Standard uncertainties (k = 1) of :attr:`parameters`, same units."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def axes(self) -> np.ndarray:
        """Coil axis unit vectors (rows e_x, e_y, e_z) in the coil frame."""
        return coil_axes(angles_deg=self.angles_deg)

    @property
    def ambient_magnitude_nt(self) -> float:
        """|B_E| in nT."""
        return float(np.linalg.norm(self.ambient_nt))

    @property
    def ambient_unit_vector(self) -> np.ndarray:
        """Direction of the ambient field in the coil frame."""
        return self.ambient_nt / np.linalg.norm(self.ambient_nt)


def _check_data(current_a, field_nt, ambient_delta_nt):
    current = np.asarray(current_a, dtype=float)
    if current.ndim != 2 or current.shape[1] != 3:
        raise ValueError(f"current_a must have shape (n, 3), got {current.shape}")
    n = current.shape[0]
    if field_nt is not None:
        field = np.asarray(field_nt, dtype=float)
        if field.shape != (n,):
            raise ValueError(f"field_nt must have shape ({n},), got {field.shape}")
        if not np.all(np.isfinite(field)):
            raise ValueError("field_nt contains non-finite values")
    if not np.all(np.isfinite(current)):
        raise ValueError("current_a contains non-finite values")
    delta = None
    if ambient_delta_nt is not None:
        delta = np.asarray(ambient_delta_nt, dtype=float)
        if delta.shape != (n,):
            raise ValueError(f"ambient_delta_nt must have shape ({n},), got {delta.shape}")
    return current, delta


def _column_rank(design: np.ndarray) -> int:
    """Rank after scaling columns to unit norm (currents² and 1 differ in scale)."""
    norm = np.linalg.norm(design, axis=0)
    return int(np.linalg.matrix_rank(design / np.where(norm > 0, norm, 1.0)))


def _algebraic_start(current: np.ndarray, field: np.ndarray) -> np.ndarray:
    """Closed-form start from B² = IᵀGI + 2cᵀI + |B_E|², linear in (G, c, |B_E|²)."""
    ix, iy, iz = current.T
    design = np.column_stack(
        [ix**2, iy**2, iz**2, 2 * ix * iy, 2 * ix * iz, 2 * iy * iz, 2 * ix, 2 * iy, 2 * iz,
         np.ones_like(ix)]
    )
    if _column_rank(design) < 10:
        raise ValueError(
            "the currents do not excite all pairs of axes together; the algebraic start "
            "needs steps with two coils on at once — pass a start from the stepwise results"
        )
    g11, g22, g33, g12, g13, g23, *c, _ = np.linalg.lstsq(design, field**2, rcond=None)[0]
    if min(g11, g22, g33) <= 0:
        raise ValueError("algebraic start failed (non-positive S²); pass a start")
    s = np.sqrt([g11, g22, g33])
    cos = np.array([g12 / (s[0] * s[1]), g13 / (s[0] * s[2]), g23 / (s[1] * s[2])])
    angles = np.arccos(np.clip(cos, -1.0, 1.0))
    a = (_axes_rad(angles) * s[:, None]).T  # columns S_i·e_i
    b = np.linalg.solve(a.T, np.asarray(c))
    return np.concatenate([s, angles, b])


def _ambient_start(s, angles, current, field):
    """Ambient vector from B² − |AI|² = 2(Aᵀb)·I + |b|², linear in (Aᵀb, |b|²)."""
    a = (_axes_rad(angles) * s[:, None]).T
    lhs = field**2 - np.sum((current @ a.T) ** 2, axis=1)
    design = np.column_stack([2 * current, np.ones(len(field))])
    if _column_rank(design) < 4:
        raise ValueError("the currents do not excite all three axes; ambient is not determined")
    c = np.linalg.lstsq(design, lhs, rcond=None)[0][:3]
    return np.linalg.solve(a.T, c)


def fit_coil_system(
    *,
    current_a,
    field_nt,
    start: Mapping[str, object] | None = None,
    ambient_delta_nt=None,
    sigma_nt=None,
    absolute_sigma: bool = False,
) -> JointFitResult:
    """Fit all coil constants, axis angles and the ambient vector at once.

    Parameters
    ----------
    current_a : array_like, shape (n, 3)
        Currents in the x, y, z coils in A, one row per sample (or step mean).
        All sequences (zero, single-axis ±I, pairs, ...) go in together.
    field_nt : array_like, shape (n,)
        Scalar magnetometer reading |B| in nT.
    start : mapping, optional
        Start values, normally the stepwise results: ``constants_nt_per_a``
        (3,), ``angles_deg`` (3,) and optionally ``ambient_nt`` (3,). Without
        ``ambient_nt`` it is solved linearly from the data; without ``start``
        everything is started from a closed-form algebraic fit, which needs
        steps with pairs of coils on together.
    ambient_delta_nt : array_like, shape (n,), optional
        Known ambient magnitude variation ΔB(t) in nT (e.g. zero-step
        interpolation minus its mean); B_E(t) = B_E·(1 + ΔB/|B_E|).
    sigma_nt : float or array_like, shape (n,), optional
        Standard uncertainty of each field reading in nT (weights).
    absolute_sigma : bool
        If true, ``sigma_nt`` is taken as absolute and the covariance is not
        rescaled by the residual variance (as ``scipy.optimize.curve_fit``).

    Returns
    -------
    JointFitResult

    Raises
    ------
    ValueError
        On malformed input, fewer than 10 samples, or unusable start values.
    """
    current, delta = _check_data(current_a, field_nt, ambient_delta_nt)
    field = np.asarray(field_nt, dtype=float)
    n = len(field)
    if n < 10:
        raise ValueError(f"need at least 10 readings for 9 parameters, got {n}")
    if sigma_nt is None:
        sigma = np.ones(n)
        if absolute_sigma:
            raise ValueError("absolute_sigma requires sigma_nt")
    else:
        sigma = np.broadcast_to(np.asarray(sigma_nt, dtype=float), (n,))
        if not np.all(sigma > 0):
            raise ValueError("sigma_nt must be positive")

    if start is None:
        x0 = _algebraic_start(current, field)
    else:
        s0 = np.asarray(start["constants_nt_per_a"], dtype=float)
        a0 = np.radians(np.asarray(start["angles_deg"], dtype=float))
        if s0.shape != (3,) or a0.shape != (3,):
            raise ValueError("start constants_nt_per_a and angles_deg must have shape (3,)")
        if start.get("ambient_nt") is not None:
            b0 = np.asarray(start["ambient_nt"], dtype=float)
            if b0.shape != (3,):
                raise ValueError("start ambient_nt must have shape (3,)")
        else:
            b0 = _ambient_start(s0, a0, current, field)
        x0 = np.concatenate([s0, a0, b0])
    _axes_rad(x0[3:6])  # validates the start angles

    def fun(x):
        return (_model(x, current, delta, jac=False)[0] - field) / sigma

    def jac(x):
        return _model(x, current, delta, jac=True)[1] / sigma[:, None]

    sol = least_squares(fun, x0, jac=jac, method="lm", x_scale="jac", xtol=1e-12, ftol=1e-12)
    x = sol.x
    j = jac(x)
    dof = n - 9
    chi2 = float(np.sum(sol.fun**2))
    # Pseudo-inverse via SVD: an exactly rank-deficient design gives inf-like
    # variances instead of a LinAlgError.
    _, sv, vt = np.linalg.svd(j, full_matrices=False)
    cov = (vt.T / sv**2) @ vt
    if not absolute_sigma:
        cov *= chi2 / dof if dof > 0 else np.inf
    cov = cov * np.outer(_TO_REPORT, _TO_REPORT)
    sd = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sd, sd)
    residual = field - _model(x, current, delta, jac=False)[0]
    return JointFitResult(
        constants_nt_per_a=x[:3].copy(),
        angles_deg=np.degrees(x[3:6]),
        ambient_nt=x[6:].copy(),
        covariance=cov,
        correlation=corr,
        residual_nt=residual,
        residual_rms_nt=float(np.sqrt(np.mean(residual**2))),
        dof=dof,
        success=bool(sol.success),
        message=str(sol.message),
        nfev=int(sol.nfev),
    )
