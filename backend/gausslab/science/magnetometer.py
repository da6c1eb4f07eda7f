"""Calibration of tri-axial magnetometers (SCIENCE.md §4, thesis ch. 4).

Two methods:

1. **In a calibrated coil system, without field nulling** (thesis eq. 33),
   :func:`calibrate_in_coil_system`. Per sensor axis

       M = M_off + S·[(B_E + B_G)·sin α_E + n·B_coil],
       n = (cos α cos β, cos α sin β, sin α),

   with B_coil = Σ S_i·I_i·e_i from the coil system's calibrated constants
   and (non-orthogonal) axes, expressed in the coil frame of
   :mod:`gausslab.science.jointfit` (e_x along x, e_y in the xy-plane). B_E is
   the remote scalar reading and B_G the previously measured gradient
   (field at the sensor site minus field at the remote site).

   Substituting a = S·sin α_E and g = S·n makes the model *linear* in
   (a, g), so the least-squares solution is found in closed form — the same
   minimum the thesis reaches with Levenberg–Marquardt, without start values.
   S = |g|, n = g/|g|.

   M_off is either given (shield measurement; the thesis's choice) or fitted.
   With B_E nearly constant during a calibration, M_off and S·sin α_E·B_E are
   collinear, so fitting M_off needs the ambient *direction* in the coil frame
   (e.g. ``JointFitResult.ambient_unit_vector`` from the coil-system fit);
   α_E is then no longer free but sin α_E = n·û_E.

2. **Scalar calibration by rotation in the Earth's field** (Merayo et al.
   2000; Olsen et al. 2003), :func:`calibrate_scalar_rotation`:
   B = P⁻¹·S⁻¹·(E − O), |B| fitted to a scalar reference with Huber weights.

Non-orthogonality angles (Olsen notation, used by both methods). For sensor
axes n_1, n_2, n_3 (the order of the columns given, U, V, W), build the
orthonormal frame x̂ = n_1, ŷ ∥ n_2 − (n_2·n_1)·n_1, ẑ = x̂ × ŷ. Then

    P = [[1, 0, 0], [−sin u1, cos u1, 0], [sin u2, sin u3, √(1 − sin²u2 − sin²u3)]]

holds the axes as rows, i.e. u1 = −asin(n_1·n_2), u2 = asin(n_1·n_3),
u3 = asin(n_3·ŷ). Equivalently ∠(U,V) = 90° + u1, ∠(U,W) = 90° − u2 and,
to first order, ∠(V,W) = 90° − u3. The thesis's eq. 34
(Δ1 = β_U + β_V, Δ2 = α_U + β_W, Δ3 = α_V + α_W) sums, per pair, the small
tilt angles of Figure 33 (not recoverable from the text) and exists only to
compare with Olsen's u1, u2, u3 (Table 26). We therefore report
Δ_k ≡ u_k computed exactly from the fitted unit vectors; the u's depend only
on the angles between the axes, so they are comparable between methods and
independent of the frame (and of a reflection).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from gausslab.science.jointfit import _column_rank, coil_field_nt

__all__ = [
    "CoilMethodCalibration",
    "ScalarCalibration",
    "axis_angles_deg",
    "calibrate_in_coil_system",
    "calibrate_scalar_rotation",
    "non_orthogonality_matrix",
    "olsen_angles_deg",
    "scalar_rotation_model",
]

_DEG = np.pi / 180.0
AXIS_PARAMETER_NAMES = ("offset_nt", "sensitivity", "ambient_angle_deg", "elevation_deg",
                        "azimuth_deg")
SCALAR_PARAMETER_NAMES = (
    "offset_u_nt", "offset_v_nt", "offset_w_nt",
    "sensitivity_u", "sensitivity_v", "sensitivity_w",
    "delta1_deg", "delta2_deg", "delta3_deg",
)


def _check_axes(axes) -> np.ndarray:
    n = np.asarray(axes, dtype=float)
    if n.shape != (3, 3):
        raise ValueError(f"axes must have shape (3, 3), got {n.shape}")
    norm = np.linalg.norm(n, axis=1)
    if np.any(norm == 0):
        raise ValueError("axes contain a zero vector")
    return n / norm[:, None]


def olsen_angles_deg(*, axes) -> np.ndarray:
    """Non-orthogonality angles u1, u2, u3 (Olsen notation) of three sensor axes.

    Parameters
    ----------
    axes : array_like, shape (3, 3)
        Sensor axis directions as rows, in the order U, V, W (any frame;
        normalised here).

    Returns
    -------
    ndarray, shape (3,)
        (u1, u2, u3) in degrees; see the module docstring for the convention.
    """
    n = _check_axes(axes)
    x = n[0]
    y = n[1] - (n[1] @ x) * x
    y /= np.linalg.norm(y)
    return np.degrees([-np.arcsin(n[0] @ n[1]), np.arcsin(n[0] @ n[2]), np.arcsin(n[2] @ y)])


def non_orthogonality_matrix(*, delta_deg) -> np.ndarray:
    """Olsen's matrix P (sensor axes as rows in the sensor's orthonormal frame).

    Parameters
    ----------
    delta_deg : array_like, shape (3,)
        (u1, u2, u3) in degrees.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    u = np.radians(np.asarray(delta_deg, dtype=float))
    if u.shape != (3,):
        raise ValueError(f"delta_deg must have shape (3,), got {u.shape}")
    return _p_matrix(u)


def _p_matrix(u):
    s1, c1 = np.sin(u[0]), np.cos(u[0])
    s2, s3 = np.sin(u[1]), np.sin(u[2])
    w2 = 1.0 - s2**2 - s3**2
    if not w2 > 0:
        raise ValueError("non-orthogonality angles too large (sin²u2 + sin²u3 ≥ 1)")
    return np.array([[1.0, 0.0, 0.0], [-s1, c1, 0.0], [s2, s3, np.sqrt(w2)]])


def axis_angles_deg(*, axes) -> np.ndarray:
    """Angles between sensor axes ∠(U,V), ∠(U,W), ∠(V,W) in degrees.

    Parameters
    ----------
    axes : array_like, shape (3, 3)
        Axis directions as rows (normalised here).
    """
    n = _check_axes(axes)
    cos = np.clip([n[0] @ n[1], n[0] @ n[2], n[1] @ n[2]], -1.0, 1.0)
    return np.degrees(np.arccos(cos))


def _propagate(f, theta, cov):
    """Linearised propagation cov_y = J·cov·Jᵀ with J by central differences.

    Steps are scaled to each parameter's standard uncertainty, so J is taken
    over the range the data actually resolve.
    """
    theta = np.asarray(theta, dtype=float)
    y0 = np.asarray(f(theta), dtype=float)
    sd = np.sqrt(np.diag(cov))
    jac = np.zeros((y0.size, theta.size))
    for k in np.flatnonzero(sd > 0):
        h = np.zeros_like(theta)
        h[k] = 1e-3 * sd[k]
        jac[:, k] = (np.asarray(f(theta + h)) - np.asarray(f(theta - h))) / (2 * h[k])
    return y0, jac @ cov @ jac.T


@dataclass(frozen=True)
class CoilMethodCalibration:
    """Result of :func:`calibrate_in_coil_system` (axes in the order U, V, W).

    Attributes
    ----------
    sensitivity : ndarray, shape (3,)
        S per axis (reading per nT of field; dimensionless for nT outputs).
    offset_nt : ndarray, shape (3,)
        M_off per axis (given or fitted).
    offset_fitted : bool
        Whether M_off was fitted.
    ambient_angle_deg : ndarray, shape (3,)
        α_E per axis (sin α_E = n·û_E), degrees.
    elevation_deg, azimuth_deg : ndarray, shape (3,)
        α and β of n = (cos α cos β, cos α sin β, sin α) in the coil frame,
        degrees. β is ill-defined (large variance) for an axis near the coil
        z axis; use ``axes``, ``axis_angles_deg`` and ``delta_deg`` there.
    axes : ndarray, shape (3, 3)
        Fitted unit vectors n (rows) in the coil frame.
    axis_angles_deg : ndarray, shape (3,)
        ∠(U,V), ∠(U,W), ∠(V,W) in degrees.
    axis_angles_covariance : ndarray, shape (3, 3)
        Their covariance in deg².
    delta_deg : ndarray, shape (3,)
        Olsen non-orthogonality angles Δ1..Δ3 (= u1..u3), degrees.
    delta_covariance : ndarray, shape (3, 3)
        Their covariance in deg².
    axis_covariance : ndarray, shape (3, 5, 5)
        Per axis, covariance of (offset_nt, sensitivity, ambient_angle_deg,
        elevation_deg, azimuth_deg) from the residual scatter (type A); rows
        and columns of a given (not fitted) offset are zero.
    residual_nt : ndarray, shape (n, 3)
        Measured minus modelled readings.
    residual_rms_nt : ndarray, shape (3,)
    dof : int
        Degrees of freedom per axis, n − 4.
    """

    sensitivity: np.ndarray
    offset_nt: np.ndarray
    offset_fitted: bool
    ambient_angle_deg: np.ndarray
    elevation_deg: np.ndarray
    azimuth_deg: np.ndarray
    axes: np.ndarray
    axis_angles_deg: np.ndarray
    axis_angles_covariance: np.ndarray
    delta_deg: np.ndarray
    delta_covariance: np.ndarray
    axis_covariance: np.ndarray
    residual_nt: np.ndarray
    residual_rms_nt: np.ndarray
    dof: int
    axis_parameter_names: tuple[str, ...] = AXIS_PARAMETER_NAMES


def calibrate_in_coil_system(
    *,
    reading_nt,
    current_a,
    coil_constants_nt_per_a,
    coil_angles_deg,
    ambient_nt,
    gradient_nt: float = 0.0,
    offset_nt=None,
    ambient_unit_vector=None,
) -> CoilMethodCalibration:
    """Calibrate a tri-axial magnetometer in a calibrated coil system (eq. 33).

    Parameters
    ----------
    reading_nt : array_like, shape (n, 3)
        Outputs of the sensor axes U, V, W (samples or step means).
    current_a : array_like, shape (n, 3)
        Currents in the x, y, z coils in A (≥ 4 distinct excitations; thesis
        Table 24 uses 7 at ±25 µT).
    coil_constants_nt_per_a : array_like, shape (3,)
        Calibrated coil constants in nT/A.
    coil_angles_deg : array_like, shape (3,)
        Calibrated angles between the coil axes (α_xy, α_xz, α_yz) in degrees.
    ambient_nt : array_like, shape (n,)
        Remote scalar magnetometer reading B_E in nT, simultaneous with the
        readings.
    gradient_nt : float
        B_G, field at the sensor site minus field at the remote site, nT.
    offset_nt : array_like, shape (3,), optional
        Known offsets M_off (e.g. from a shield measurement). If omitted they
        are fitted, which requires ``ambient_unit_vector``.
    ambient_unit_vector : array_like, shape (3,), optional
        Direction of the ambient field in the coil frame. Only used (and
        required) when ``offset_nt`` is omitted.

    Returns
    -------
    CoilMethodCalibration

    Raises
    ------
    ValueError
        On malformed input, too few distinct excitations, or both/neither of
        the offset options when they conflict.
    """
    m = np.asarray(reading_nt, dtype=float)
    current = np.asarray(current_a, dtype=float)
    ambient = np.asarray(ambient_nt, dtype=float)
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"reading_nt must have shape (n, 3), got {m.shape}")
    n = m.shape[0]
    if current.shape != (n, 3):
        raise ValueError(f"current_a must have shape ({n}, 3), got {current.shape}")
    if ambient.shape != (n,):
        raise ValueError(f"ambient_nt must have shape ({n},), got {ambient.shape}")
    for name, arr in (("reading_nt", m), ("current_a", current), ("ambient_nt", ambient)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains non-finite values")
    if n < 5:
        raise ValueError(f"need at least 5 readings for 4 unknowns per axis, got {n}")

    b_coil = coil_field_nt(current_a=current, constants_nt_per_a=coil_constants_nt_per_a,
                           angles_deg=coil_angles_deg)
    b_site = ambient + float(gradient_nt)

    fitted = offset_nt is None
    if fitted:
        if ambient_unit_vector is None:
            raise ValueError(
                "fitting the offsets needs ambient_unit_vector (direction of B_E in the coil "
                "frame): with B_E nearly constant, M_off and S·sin α_E·B_E are not separable"
            )
        u_e = np.asarray(ambient_unit_vector, dtype=float)
        if u_e.shape != (3,):
            raise ValueError(f"ambient_unit_vector must have shape (3,), got {u_e.shape}")
        u_e = u_e / np.linalg.norm(u_e)
        design = np.column_stack([np.ones(n), b_site[:, None] * u_e + b_coil])
        offset = np.zeros(3)
    else:
        if ambient_unit_vector is not None:
            raise ValueError("give either offset_nt or ambient_unit_vector, not both")
        offset = np.asarray(offset_nt, dtype=float)
        if offset.shape != (3,):
            raise ValueError(f"offset_nt must have shape (3,), got {offset.shape}")
        design = np.column_stack([b_site, b_coil])
    if _column_rank(design) < 4:
        raise ValueError("the excitations do not determine all 4 unknowns per axis; apply at "
                         "least 4 independent coil field combinations (thesis Table 24)")

    # Linear least squares for all three axes at once: θ = (a or M_off, g).
    theta, *_ = np.linalg.lstsq(design, m - offset, rcond=None)  # (4, 3)
    residual = m - offset - design @ theta
    dof = n - 4
    s2 = np.sum(residual**2, axis=0) / dof
    xtx_inv = np.linalg.inv(design.T @ design)

    def axis_quantities(th):
        # (offset, S, α_E, α, β) of one axis from θ = (a | M_off, g).
        g = th[1:]
        s = np.linalg.norm(g)
        n_vec = g / s
        if fitted:
            off, sin_e = th[0], n_vec @ u_e
        else:
            off, sin_e = 0.0, th[0] / s
        if abs(sin_e) > 1:
            raise ValueError("fitted |S·sin α_E| exceeds S; the ambient term is not resolved")
        return np.array([off, s, np.degrees(np.arcsin(sin_e)), np.degrees(np.arcsin(n_vec[2])),
                         np.degrees(np.arctan2(n_vec[1], n_vec[0]))])

    quantities = np.empty((3, 5))
    axis_cov = np.empty((3, 5, 5))
    theta_cov = np.zeros((12, 12))
    for i in range(3):
        cov_i = s2[i] * xtx_inv
        theta_cov[4 * i:4 * i + 4, 4 * i:4 * i + 4] = cov_i
        quantities[i], axis_cov[i] = _propagate(axis_quantities, theta[:, i], cov_i)
    if not fitted:
        quantities[:, 0] = offset
    axes = theta[1:].T / quantities[:, 1:2]

    def pair_quantities(flat):
        g = flat.reshape(3, 4)[:, 1:]
        return np.concatenate([axis_angles_deg(axes=g), olsen_angles_deg(axes=g)])

    pairs, pairs_cov = _propagate(pair_quantities, theta.T.ravel(), theta_cov)
    return CoilMethodCalibration(
        sensitivity=quantities[:, 1],
        offset_nt=quantities[:, 0],
        offset_fitted=fitted,
        ambient_angle_deg=quantities[:, 2],
        elevation_deg=quantities[:, 3],
        azimuth_deg=quantities[:, 4],
        axes=axes,
        axis_angles_deg=pairs[:3],
        axis_angles_covariance=pairs_cov[:3, :3],
        delta_deg=pairs[3:],
        delta_covariance=pairs_cov[3:, 3:],
        axis_covariance=axis_cov,
        residual_nt=residual,
        residual_rms_nt=np.sqrt(np.mean(residual**2, axis=0)),
        dof=dof,
    )


# --- scalar calibration by rotation ------------------------------------------------------


def _rotation_model(x, reading, *, jac):
    """|B| with B = P⁻¹·S⁻¹·(E − O); x = (O [nT], S [1], u [rad])."""
    o, s, u = x[:3], x[3:6], x[6:]
    p = _p_matrix(u)
    p_inv = np.linalg.inv(p)
    y = (reading - o) / s
    b = y @ p_inv.T
    field = np.linalg.norm(b, axis=1)
    if not jac:
        return field, None
    z = (b / field[:, None]) @ p_inv  # rows: B̂ᵀ·P⁻¹, so d|B| = z·(dy − dP·B)
    s1, c1 = np.sin(u[0]), np.cos(u[0])
    s2, c2 = np.sin(u[1]), np.cos(u[1])
    s3, c3 = np.sin(u[2]), np.cos(u[2])
    w = p[2, 2]
    j = np.empty((len(field), 9))
    j[:, :3] = -z / s
    j[:, 3:6] = -z * y / s
    j[:, 6] = z[:, 1] * (c1 * b[:, 0] + s1 * b[:, 1])
    j[:, 7] = -z[:, 2] * (c2 * b[:, 0] - s2 * c2 / w * b[:, 2])
    j[:, 8] = -z[:, 2] * (c3 * b[:, 1] - s3 * c3 / w * b[:, 2])
    return field, j


_TO_REPORT = np.array([1.0] * 6 + [1 / _DEG] * 3)


def scalar_rotation_model(*, parameters, reading_nt):
    """Field magnitude |P⁻¹·S⁻¹·(E − O)| and its Jacobian.

    Parameters
    ----------
    parameters : array_like, shape (9,)
        Offsets O in nT, sensitivities S (dimensionless), (u1, u2, u3) in
        degrees — the order of ``SCALAR_PARAMETER_NAMES``.
    reading_nt : array_like, shape (n, 3)
        Raw outputs E of the axes U, V, W.

    Returns
    -------
    field_nt : ndarray, shape (n,)
    jacobian : ndarray, shape (n, 9)
        ∂|B|/∂parameter in nT per nT, nT per unit sensitivity, nT per degree.
    """
    x = np.asarray(parameters, dtype=float).copy()
    if x.shape != (9,):
        raise ValueError(f"parameters must have shape (9,), got {x.shape}")
    reading = np.asarray(reading_nt, dtype=float)
    if reading.ndim != 2 or reading.shape[1] != 3:
        raise ValueError(f"reading_nt must have shape (n, 3), got {reading.shape}")
    x[6:] *= _DEG
    field, j = _rotation_model(x, reading, jac=True)
    return field, j / _TO_REPORT


def _ellipsoid_start(reading, reference):
    """Closed-form start: the readings lie on the ellipsoid (E−O)ᵀQ(E−O) = F², Q = MᵀM,
    M = P⁻¹S⁻¹ lower triangular.

    F is nearly constant in a rotation calibration, so F² is not separable from
    the quadric's constant term: fit the quadric EᵀQE − 2hᵀE + c = 0 up to scale
    (smallest singular vector), then scale it to the median reference.
    """
    scale = float(np.median(reference))  # O(1) columns
    e1, e2, e3 = (reading / scale).T
    design = np.column_stack([e1**2, e2**2, e3**2, 2 * e1 * e2, 2 * e1 * e3, 2 * e2 * e3,
                              -2 * e1, -2 * e2, -2 * e3, np.ones_like(e1)])
    _, sv, vt = np.linalg.svd(design, full_matrices=False)
    if sv[-2] <= 1e-10 * sv[0]:
        raise ValueError("the attitudes do not cover enough directions to determine the "
                         "9 parameters; rotate the sensor through more orientations")
    q11, q22, q33, q12, q13, q23, h1, h2, h3, c = vt[-1]
    q = np.array([[q11, q12, q13], [q12, q22, q23], [q13, q23, q33]])
    h = np.array([h1, h2, h3])
    if np.trace(q) < 0:  # the singular vector's sign is arbitrary
        q, h, c = -q, -h, -c
    o = np.linalg.solve(q, h)
    kappa = h @ o - c  # (E−O)ᵀQ(E−O) = κ on the data
    if not kappa > 0:
        raise ValueError("algebraic start failed (readings do not lie on an ellipsoid)")
    q = q / kappa
    try:
        # Q = MᵀM with M lower triangular: Cholesky of the index-reversed matrix.
        r = np.linalg.cholesky(q[::-1, ::-1]).T
    except np.linalg.LinAlgError:
        raise ValueError("algebraic start failed (quadratic form not positive definite)")
    sp = np.linalg.inv(r[::-1, ::-1])  # rows S_i·p_i
    s = np.linalg.norm(sp, axis=1)
    p = sp / s[:, None]
    u = np.array([-np.arcsin(p[1, 0]), np.arcsin(p[2, 0]), np.arcsin(p[2, 1])])
    return np.concatenate([scale * o, s, u])


@dataclass(frozen=True)
class ScalarCalibration:
    """Result of :func:`calibrate_scalar_rotation` (axes in the order U, V, W).

    Attributes
    ----------
    offset_nt : ndarray, shape (3,)
        Offsets O in nT.
    sensitivity : ndarray, shape (3,)
        Scale values S (dimensionless for nT outputs).
    delta_deg : ndarray, shape (3,)
        Non-orthogonality angles u1, u2, u3 (Olsen), degrees.
    covariance : ndarray, shape (9, 9)
        Covariance of (O, S, u) in nT², 1, deg² (Huber M-estimator, see
        :func:`calibrate_scalar_rotation`).
    correlation : ndarray, shape (9, 9)
    weights : ndarray, shape (n,)
        Final Huber weights min(1, c·σ/|r|); 1 for fully used readings.
    downweighted_index : ndarray of int
        Indices of readings with weight < 1 (reported, not dropped).
    robust_sigma_nt : float
        Residual scale 1.4826·MAD in nT.
    residual_nt : ndarray, shape (n,)
        Reference minus calibrated |B|, nT.
    residual_rms_nt : float
        Unweighted rms of all residuals.
    huber_c : float or None
    """

    offset_nt: np.ndarray
    sensitivity: np.ndarray
    delta_deg: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    weights: np.ndarray
    downweighted_index: np.ndarray
    robust_sigma_nt: float
    residual_nt: np.ndarray
    residual_rms_nt: float
    huber_c: float | None
    success: bool
    parameter_names: tuple[str, ...] = SCALAR_PARAMETER_NAMES

    @property
    def parameters(self) -> np.ndarray:
        """(O, S, u) in nT, 1, degrees."""
        return np.concatenate([self.offset_nt, self.sensitivity, self.delta_deg])

    @property
    def standard_uncertainty(self) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance))

    @property
    def axes(self) -> np.ndarray:
        """Sensor axes (rows of P) in the sensor's orthonormal frame."""
        return non_orthogonality_matrix(delta_deg=self.delta_deg)

    @property
    def axis_angles_deg(self) -> np.ndarray:
        """∠(U,V), ∠(U,W), ∠(V,W) in degrees."""
        return axis_angles_deg(axes=self.axes)

    def calibrated_field_nt(self, *, reading_nt) -> np.ndarray:
        """Apply the calibration: B = P⁻¹·S⁻¹·(E − O), shape (n, 3), nT."""
        e = np.asarray(reading_nt, dtype=float)
        return ((e - self.offset_nt) / self.sensitivity) @ np.linalg.inv(self.axes).T


def _robust_sigma(r):
    return 1.4826 * float(np.median(np.abs(r - np.median(r))))


def calibrate_scalar_rotation(
    *,
    reading_nt,
    reference_nt,
    huber_c: float | None = 1.5,
    max_iter: int = 10,
) -> ScalarCalibration:
    """Scalar calibration of a vector magnetometer rotated in the Earth's field.

    Fits offsets O, sensitivities S and the non-orthogonality angles u of
    B = P⁻¹·S⁻¹·(E − O) so that |B| matches the scalar reference. The start is
    the closed-form quadric fit; the refinement is Gauss–Newton with the
    analytic Jacobian and Huber's loss (scale c·σ, σ = 1.4826·MAD of the
    residuals, iterated until σ settles).

    The covariance is Huber's (1981) asymptotic form for M-estimators (as
    statsmodels' RLM 'H1'): K²·[Σψ²/(n−p)]/[mean ψ']²·(JᵀJ)⁻¹,
    K = 1 + (p/n)·var(ψ')/mean(ψ')²; it reduces to s²·(JᵀJ)⁻¹ for least squares.

    Parameters
    ----------
    reading_nt : array_like, shape (n, 3)
        Raw outputs E of the axes U, V, W at n attitudes, nT.
    reference_nt : array_like, shape (n,)
        Scalar reference |B| at the sensor (Overhauser, gradient-corrected), nT.
    huber_c : float or None
        Huber threshold in units of σ; ``None`` gives plain least squares.
    max_iter : int
        Maximum number of scale updates.

    Returns
    -------
    ScalarCalibration
    """
    reading = np.asarray(reading_nt, dtype=float)
    reference = np.asarray(reference_nt, dtype=float)
    if reading.ndim != 2 or reading.shape[1] != 3:
        raise ValueError(f"reading_nt must have shape (n, 3), got {reading.shape}")
    n = reading.shape[0]
    if reference.shape != (n,):
        raise ValueError(f"reference_nt must have shape ({n},), got {reference.shape}")
    if not (np.all(np.isfinite(reading)) and np.all(np.isfinite(reference))):
        raise ValueError("readings contain non-finite values")
    if n < 12:
        raise ValueError(f"need at least 12 attitudes for 9 parameters, got {n}")
    if huber_c is not None and not huber_c > 0:
        raise ValueError("huber_c must be positive or None")

    def fun(x):
        return _rotation_model(x, reading, jac=False)[0] - reference

    def jac(x):
        return _rotation_model(x, reading, jac=True)[1]

    x = _ellipsoid_start(reading, reference)
    sol = least_squares(fun, x, jac=jac, method="lm", xtol=1e-12, ftol=1e-12)
    x, success = sol.x, sol.success
    sigma = _robust_sigma(sol.fun)
    if huber_c is not None and sigma > 0:
        for _ in range(max_iter):
            sol = least_squares(fun, x, jac=jac, method="trf", loss="huber",
                                f_scale=huber_c * sigma, xtol=1e-12, ftol=1e-12)
            x, success = sol.x, sol.success
            new_sigma = _robust_sigma(sol.fun)
            if abs(new_sigma - sigma) <= 1e-3 * sigma:
                sigma = new_sigma
                break
            sigma = new_sigma

    r = fun(x)
    j = jac(x)
    p = 9
    if huber_c is None or sigma == 0:
        psi, dpsi = r, np.ones(n)
    else:
        t = huber_c * sigma
        psi, dpsi = np.clip(r, -t, t), (np.abs(r) <= t).astype(float)
    m_dpsi = dpsi.mean()
    if m_dpsi == 0:
        raise ValueError("all readings are outliers under the Huber threshold")
    k = 1.0 + p / n * dpsi.var() / m_dpsi**2
    _, sv, vt = np.linalg.svd(j, full_matrices=False)
    cov = k**2 * (np.sum(psi**2) / (n - p)) / m_dpsi**2 * ((vt.T / sv**2) @ vt)
    cov *= np.outer(_TO_REPORT, _TO_REPORT)
    sd = np.sqrt(np.diag(cov))
    weights = np.ones(n) if huber_c is None or sigma == 0 else np.minimum(
        1.0, huber_c * sigma / np.maximum(np.abs(r), 1e-300))
    return ScalarCalibration(
        offset_nt=x[:3].copy(),
        sensitivity=x[3:6].copy(),
        delta_deg=np.degrees(x[6:]),
        covariance=cov,
        correlation=cov / np.outer(sd, sd),
        weights=weights,
        downweighted_index=np.flatnonzero(weights < 1.0),
        robust_sigma_nt=sigma,
        residual_nt=-r,
        residual_rms_nt=float(np.sqrt(np.mean(r**2))),
        huber_c=huber_c,
        success=bool(success),
    )
