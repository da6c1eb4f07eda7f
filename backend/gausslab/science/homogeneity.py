"""Coil systems and field homogeneity (SCIENCE.md §8; thesis 1.1, Tables 1–3).

A coil system is a set of coaxial loops on the z axis — circles (radius) or
squares (side, sides parallel to x and y) — each with an axial position and an
ampere-turn weight (turns; a negative weight reverses the current). Fields
are exact: the circular-loop elliptic-integral formula (``scipy.special``'s
``ellipk(m)``/``ellipe(m)`` take m = k²) and Biot–Savart for the straight
segments of square loops. Lengths in m, current in A, field in nT
(μ0/4π = 100 nT·m/A).

Standard proportions (``d`` = coil diameter or side, Table 3 after
Kirschvink 1992; the factories are sized by the largest coil):

=================  ======  ===========================  ===================
system             shape   positions / d                ampere-turns
=================  ======  ===========================  ===================
Helmholtz          circle  ±0.25                        1/1
Helmholtz          square  ±0.2723 (d = 0.5445·side)    1/1
Maxwell            circle  0, ±√(3/7)·R; radii R√(4/7)  64/49 (centre/side)
Braunbek           circle  ±1.107·a1, ±0.364·a1;        1/1/1/1
                           radii a1, 1.309·a1
Lee-Whiting        circle  ±0.4704, ±0.1216             9/4/4/9
Merritt (3)        square  0, ±0.4106                   39/20/39 (outer/centre)
Merritt (4)        square  ±0.5055, ±0.1281             26/11/11/26
Alldred–Scollar    square  ±0.5254 (side 0.955 d),      21/11/11/21
                           ±0.1441 (side d)
Rubens             square  0, ±0.25, ±0.5               19/4/10/4/19
=================  ======  ===========================  ===================

Homogeneity is the relative vector deviation |B(r) − B(0)|/|B(0)|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ellipe, ellipk, elliprd

__all__ = [
    "CoilSystem",
    "FieldMap",
    "Loop",
    "SensorVolumeVariation",
    "alldred_scollar",
    "braunbek",
    "center_field_nt_per_a",
    "field_map",
    "field_nt",
    "helmholtz",
    "homogeneous_cube_half_side_m",
    "homogeneous_radius_m",
    "lee_whiting",
    "maxwell",
    "merritt_3",
    "merritt_4",
    "relative_deviation",
    "rubens",
    "sensor_volume_variation",
    "square_helmholtz",
]

_MU0_OVER_4PI = 100.0  # nT·m/A


@dataclass(frozen=True)
class Loop:
    """One coil of a coaxial system.

    Attributes
    ----------
    shape : {'circle', 'square'}
    size_m : float
        Radius (circle) or side length (square) in m.
    z_m : float
        Axial position of the loop plane in m.
    turns : float
        Ampere-turn weight (number of turns; negative reverses the current).
    """

    shape: str
    size_m: float
    z_m: float
    turns: float

    def __post_init__(self):
        if self.shape not in ("circle", "square"):
            raise ValueError(f"loop shape must be 'circle' or 'square', got {self.shape!r}")
        if not self.size_m > 0:
            raise ValueError(f"loop size must be positive, got {self.size_m}")


@dataclass(frozen=True)
class CoilSystem:
    """Coaxial loops on the z axis.

    Attributes
    ----------
    name : str
    loops : tuple of Loop
    reference_m : float
        Characteristic size R (largest radius or half-side) for r/R.
    """

    name: str
    loops: tuple[Loop, ...]
    reference_m: float


def _system(name, shape, sizes, positions, turns, reference):
    loops = tuple(Loop(shape, float(s), float(z), float(n))
                  for s, z, n in zip(sizes, positions, turns, strict=True))
    return CoilSystem(name=name, loops=loops, reference_m=float(reference))


def _positive(name, value):
    if not value > 0:
        raise ValueError(f"{name} must be positive, got {value}")


def helmholtz(*, radius_m: float, turns: float = 1.0) -> CoilSystem:
    """Circular Helmholtz pair: radius R at z = ±R/2, ``turns`` each."""
    _positive("radius_m", radius_m)
    r = radius_m
    return _system("Helmholtz", "circle", [r, r], [-r / 2, r / 2], [turns, turns], r)


def square_helmholtz(*, side_m: float, turns: float = 1.0) -> CoilSystem:
    """Square Helmholtz pair: separation 0.5445·side (z = ±0.27225·side)."""
    _positive("side_m", side_m)
    d = side_m
    z = 0.5445 * d / 2
    return _system("square Helmholtz", "square", [d, d], [-z, z], [turns, turns], d / 2)


def maxwell(*, radius_m: float, turns: float = 64.0) -> CoilSystem:
    """Maxwell coil: centre coil R with ``turns``; side coils R√(4/7) at ±R√(3/7) with
    turns·49/64."""
    _positive("radius_m", radius_m)
    r = radius_m
    rs, zs, ns = r * np.sqrt(4 / 7), r * np.sqrt(3 / 7), turns * 49 / 64
    return _system("Maxwell", "circle", [rs, r, rs], [-zs, 0.0, zs], [ns, turns, ns], r)


def braunbek(*, radius_m: float, turns: float = 1.0) -> CoilSystem:
    """Braunbek four-coil system (thesis ratios, equal turns and current).

    ``radius_m`` is the radius a2 of the larger, inner pair; the outer pair has
    a1 = a2/1.309 at ±1.107·a1, the inner pair sits at ±0.364·a1.
    """
    _positive("radius_m", radius_m)
    a2 = radius_m
    a1 = a2 / 1.309
    z1, z2 = 1.107 * a1, 0.364 * a1
    return _system("Braunbek", "circle", [a1, a2, a2, a1], [-z1, -z2, z2, z1], [turns] * 4, a2)


def lee_whiting(*, radius_m: float, turns: float = 1.0) -> CoilSystem:
    """Lee-Whiting four circular coils: ±0.9408·R and ±0.2432·R, ampere-turns 9/4/4/9."""
    _positive("radius_m", radius_m)
    d = 2 * radius_m
    z1, z2 = 0.4704 * d, 0.1216 * d
    t = np.array([9, 4, 4, 9]) * turns
    return _system("Lee-Whiting", "circle", [radius_m] * 4, [-z1, -z2, z2, z1], t, radius_m)


def merritt_3(*, side_m: float, turns: float = 1.0) -> CoilSystem:
    """Merritt et al. three square coils: 0 and ±0.4106·side, ampere-turns 39/20/39."""
    _positive("side_m", side_m)
    d = side_m
    z = 0.4106 * d
    t = np.array([39, 20, 39]) * turns
    return _system("Merritt 3-coil", "square", [d] * 3, [-z, 0.0, z], t, d / 2)


def merritt_4(*, side_m: float, turns: float = 1.0) -> CoilSystem:
    """Merritt et al. four square coils: ±0.5055·side, ±0.1281·side, ampere-turns 26/11/11/26."""
    _positive("side_m", side_m)
    d = side_m
    z1, z2 = 0.5055 * d, 0.1281 * d
    t = np.array([26, 11, 11, 26]) * turns
    return _system("Merritt 4-coil", "square", [d] * 4, [-z1, -z2, z2, z1], t, d / 2)


def alldred_scollar(*, side_m: float, turns: float = 1.0) -> CoilSystem:
    """Alldred–Scollar four square coils: outer side 0.955·d at ±0.5254·d, inner side d at
    ±0.1441·d, ampere-turns 21/11/11/21."""
    _positive("side_m", side_m)
    d = side_m
    z1, z2 = 0.5254 * d, 0.1441 * d
    t = np.array([21, 11, 11, 21]) * turns
    sizes = [0.955 * d, d, d, 0.955 * d]
    return _system("Alldred-Scollar", "square", sizes, [-z1, -z2, z2, z1], t, d / 2)


def rubens(*, side_m: float, turns: float = 1.0) -> CoilSystem:
    """Rubens five square coils: 0, ±0.25·side, ±0.5·side, ampere-turns 19/4/10/4/19."""
    _positive("side_m", side_m)
    d = side_m
    t = np.array([19, 4, 10, 4, 19]) * turns
    return _system("Rubens", "square", [d] * 5, np.array([-0.5, -0.25, 0, 0.25, 0.5]) * d, t,
                   d / 2)


# --- fields ------------------------------------------------------------------------------


def _circle_field(a, z0, points):
    """Field of a unit-current circular loop (radius a, plane z = z0), nT; (n, 3).

    B_z = μ0I/(2π√Q)·[K + (a² − ρ² − z²)/D·E] with m = k² = 4aρ/Q,
    Q = (a + ρ)² + z², D = (a − ρ)² + z². The textbook B_ρ bracket
    −K + (a² + ρ² + z²)/D·E is O(k⁴) from O(1) terms; with Carlson's forms
    (DLMF 19.25.1) it becomes (k²/2)·G, G = [R_D(0, 1, k'²) − R_D(0, k'², 1)]/3,
    which loses only ~ε/k² — and within m < 1e-5 of the axis the series
    B_ρ = −(ρ/2)·∂B_z/∂z is used (relative error ~ m²).
    """
    x, y, z = points[:, 0], points[:, 1], points[:, 2] - z0
    rho = np.hypot(x, y)
    q = (a + rho) ** 2 + z**2
    d = (a - rho) ** 2 + z**2
    m = 4 * a * rho / q
    kc2 = d / q  # k'² = 1 − m without the cancellation near the wire
    c = 2 * _MU0_OVER_4PI / np.sqrt(q)  # μ0 I/(2π √Q)
    bz = c * (ellipk(m) + (a**2 - rho**2 - z**2) / d * ellipe(m))
    g = (elliprd(0.0, 1.0, kc2) - elliprd(0.0, kc2, 1.0)) / 3
    near_axis = m < 1e-5
    with np.errstate(invalid="ignore", divide="ignore"):
        # B_ρ/ρ = c·z·(k²/2)·G/ρ² = c·z·2a·G/(Q·ρ)
        br_over_rho = np.where(
            near_axis,
            3 * np.pi * _MU0_OVER_4PI * a**2 * z / (a**2 + z**2) ** 2.5,
            c * z * 2 * a * g / (q * rho),
        )
    return np.column_stack([br_over_rho * x, br_over_rho * y, bz])


def _square_segments(side, z0):
    h = side / 2
    corners = np.array([[-h, -h, z0], [h, -h, z0], [h, h, z0], [-h, h, z0]])
    return corners, np.roll(corners, -1, axis=0)  # counter-clockwise seen from +z


def _segments_field(starts, ends, weights, points):
    """Biot–Savart field of straight segments (A → B, weight = current), nT; (n, 3).

    B = μ0I/4π · (r1 × r2)(|r1| + |r2|) / (|r1||r2|(|r1||r2| + r1·r2)), r1 = P − A, r2 = P − B.
    """
    px, py, pz = (points[:, i : i + 1] for i in range(3))  # (n, 1) against (s,) segments
    x1, y1, z1 = px - starts[:, 0], py - starts[:, 1], pz - starts[:, 2]
    x2, y2, z2 = px - ends[:, 0], py - ends[:, 1], pz - ends[:, 2]
    n1 = np.sqrt(x1 * x1 + y1 * y1 + z1 * z1)
    n2 = np.sqrt(x2 * x2 + y2 * y2 + z2 * z2)
    n12 = n1 * n2
    with np.errstate(invalid="ignore", divide="ignore"):
        f = weights * (n1 + n2) / (n12 * (n12 + x1 * x2 + y1 * y2 + z1 * z2))
    return _MU0_OVER_4PI * np.column_stack([
        np.sum(f * (y1 * z2 - z1 * y2), axis=1),
        np.sum(f * (z1 * x2 - x1 * z2), axis=1),
        np.sum(f * (x1 * y2 - y1 * x2), axis=1),
    ])


def field_nt(*, system: CoilSystem, points_m, current_a: float = 1.0) -> np.ndarray:
    """Magnetic field of a coil system.

    Parameters
    ----------
    system : CoilSystem
    points_m : array_like, shape (..., 3)
        Observation points in m (system axis = z, centre at the origin).
    current_a : float
        Current in A through every turn.

    Returns
    -------
    ndarray, shape (..., 3)
        Field in nT. Not finite on a conductor.
    """
    p = np.asarray(points_m, dtype=float)
    if p.shape[-1:] != (3,):
        raise ValueError(f"points_m must have a last axis of length 3, got {p.shape}")
    flat = p.reshape(-1, 3)
    b = np.zeros_like(flat)
    starts, ends, weights = [], [], []
    for loop in system.loops:
        if loop.shape == "circle":
            b += loop.turns * _circle_field(loop.size_m, loop.z_m, flat)
        else:
            s, e = _square_segments(loop.size_m, loop.z_m)
            starts.append(s)
            ends.append(e)
            weights.append(np.full(4, loop.turns))
    if starts:
        s, e, w = np.vstack(starts), np.vstack(ends), np.concatenate(weights)
        chunk = max(1, 500_000 // len(w))  # bound the (points × segments) temporaries
        for i in range(0, len(flat), chunk):
            b[i:i + chunk] += _segments_field(s, e, w, flat[i:i + chunk])
    return (current_a * b).reshape(p.shape)


def center_field_nt_per_a(*, system: CoilSystem) -> float:
    """Axial field at the centre per ampere (the design coil constant), nT/A."""
    return float(field_nt(system=system, points_m=np.zeros(3))[2])


def relative_deviation(*, system: CoilSystem, points_m, center_m=(0.0, 0.0, 0.0)) -> np.ndarray:
    """|B(r) − B(c)|/|B(c)| at the points (dimensionless), shape (...)."""
    b0 = field_nt(system=system, points_m=np.asarray(center_m, dtype=float))
    b = field_nt(system=system, points_m=points_m)
    return np.linalg.norm(b - b0, axis=-1) / np.linalg.norm(b0)


# --- homogeneous region ------------------------------------------------------------------


@dataclass(frozen=True)
class FieldMap:
    """Field on a rectilinear grid, from :func:`field_map`.

    Attributes
    ----------
    x_m, y_m, z_m : ndarray
        Grid axes in m.
    field_nt : ndarray, shape (nx, ny, nz, 3)
    deviation : ndarray, shape (nx, ny, nz)
        |B − B(0)|/|B(0)|.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    field_nt: np.ndarray
    deviation: np.ndarray

    def volume_within_m3(self, *, tolerance: float) -> float:
        """Volume of grid cells with deviation ≤ tolerance (uniform grid), m³."""
        cell = 1.0
        for axis in (self.x_m, self.y_m, self.z_m):
            step = np.diff(axis)
            if len(axis) < 2 or not np.allclose(step, step[0]):
                raise ValueError("volume_within_m3 needs uniform grid axes with ≥ 2 points")
            cell *= step[0]
        return float(np.count_nonzero(self.deviation <= tolerance) * cell)


def field_map(*, system: CoilSystem, x_m, y_m, z_m, current_a: float = 1.0) -> FieldMap:
    """Field and homogeneity on the grid x_m × y_m × z_m (1-D axes in m)."""
    axes = [np.asarray(a, dtype=float).ravel() for a in (x_m, y_m, z_m)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    b = field_nt(system=system, points_m=grid, current_a=current_a)
    b0 = field_nt(system=system, points_m=np.zeros(3), current_a=current_a)
    dev = np.linalg.norm(b - b0, axis=-1) / np.linalg.norm(b0)
    return FieldMap(x_m=axes[0], y_m=axes[1], z_m=axes[2], field_nt=b, deviation=dev)


def _octant_directions(n):
    """About n unit vectors with x, y, z ≥ 0: a Fibonacci lattice on the whole sphere
    folded into the first octant (all the systems here are mirror-symmetric in x, y, z)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z**2)
    d = np.abs(np.column_stack([r * np.cos(phi), r * np.sin(phi), z]))
    return np.vstack([d, [[1, 0, 0], [0, 0, 1], [1, 1, 0] / np.sqrt(2)]])


def _cube_surface(n):
    """Points on the octant part of the unit cube surface (max-norm 1)."""
    u = np.linspace(0, 1, n)
    a, b = (g.ravel() for g in np.meshgrid(u, u))
    one = np.ones_like(a)
    return np.vstack([np.column_stack([one, a, b]), np.column_stack([a, one, b]),
                      np.column_stack([a, b, one])])


def _largest_scale(system, shape_points, tolerance, r_max):
    """Largest s with max deviation over s·shape_points ≤ tolerance for every s' ≤ s."""
    _positive("tolerance", tolerance)

    def worst(s):
        return float(np.max(relative_deviation(system=system, points_m=s * shape_points)))

    radii = np.linspace(0, r_max, 201)[1:]
    pts = radii[:, None, None] * shape_points[None]
    dev = relative_deviation(system=system, points_m=pts).max(axis=1)
    over = np.flatnonzero(~(dev <= tolerance))
    if len(over) == 0:
        return float(r_max)
    lo = 0.0 if over[0] == 0 else radii[over[0] - 1]
    hi = radii[over[0]]
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if worst(mid) <= tolerance else (lo, mid)
    return float(lo)


def _clearance(system):
    """Distance from the centre to the nearest conductor, m."""
    d = []
    for loop in system.loops:
        half = loop.size_m if loop.shape == "circle" else loop.size_m / 2
        d.append(np.hypot(half, loop.z_m))
    return min(d)


def homogeneous_radius_m(*, system: CoilSystem, tolerance: float = 1e-4,
                         n_directions: int = 400) -> float:
    """Radius of the largest centred sphere with |B − B(0)|/|B(0)| ≤ tolerance.

    The sphere surface is sampled with ``n_directions`` directions per octant
    (the systems are mirror-symmetric in x, y, z) at 200 radii, then the first
    crossing is refined by bisection.
    """
    return _largest_scale(system, _octant_directions(n_directions), tolerance,
                          0.95 * _clearance(system))


def homogeneous_cube_half_side_m(*, system: CoilSystem, tolerance: float = 1e-4,
                                 n_per_edge: int = 21) -> float:
    """Half-side of the largest centred, axis-aligned cube within the tolerance."""
    return _largest_scale(system, _cube_surface(n_per_edge), tolerance,
                          0.95 * _clearance(system) / np.sqrt(3))


@dataclass(frozen=True)
class SensorVolumeVariation:
    """Field variation over a magnetometer's sensor volume (budget input).

    Attributes
    ----------
    max_deviation_nt_per_a : float
        max |B(r) − B(c)| over the sensor box, nT per A of coil current.
    max_relative_deviation : float
        The same relative to |B(c)|.
    u_relative : float
        Standard uncertainty for the budget: the field over the volume is
        taken as rectangular within ±max_relative_deviation, u = a/√3.
    gradient_nt_per_m_per_a : ndarray, shape (3, 3)
        ∂B_i/∂x_j at the sensor centre, nT/m per A (central differences).
    """

    max_deviation_nt_per_a: float
    max_relative_deviation: float
    u_relative: float
    gradient_nt_per_m_per_a: np.ndarray


def sensor_volume_variation(*, system: CoilSystem, half_size_m, center_m=(0.0, 0.0, 0.0),
                            n_per_axis: int = 5) -> SensorVolumeVariation:
    """Field variation over a box-shaped sensor volume.

    Parameters
    ----------
    system : CoilSystem
    half_size_m : array_like, shape (3,)
        Half-extent of the sensor volume along x, y, z in m (e.g. a fluxgate
        tri-axial sensor head, ~0.02 m).
    center_m : array_like, shape (3,)
        Position of the sensor centre in m (an off-centre sensor sees a
        first-order gradient).
    n_per_axis : int
        Grid points per axis over the box (odd includes the centre planes).

    Returns
    -------
    SensorVolumeVariation
    """
    half = np.broadcast_to(np.asarray(half_size_m, dtype=float), (3,))
    c = np.asarray(center_m, dtype=float)
    if np.any(half < 0) or c.shape != (3,):
        raise ValueError("half_size_m must be non-negative and center_m of shape (3,)")
    u = np.linspace(-1, 1, n_per_axis)
    grid = np.stack(np.meshgrid(u, u, u, indexing="ij"), axis=-1).reshape(-1, 3) * half + c
    b0 = field_nt(system=system, points_m=c)
    diff = np.linalg.norm(field_nt(system=system, points_m=grid) - b0, axis=1)
    h = 1e-5 * system.reference_m
    steps = np.eye(3) * h
    grad = ((field_nt(system=system, points_m=c + steps)
             - field_nt(system=system, points_m=c - steps)) / (2 * h)).T
    rel = float(diff.max() / np.linalg.norm(b0))
    return SensorVolumeVariation(
        max_deviation_nt_per_a=float(diff.max()),
        max_relative_deviation=rel,
        u_relative=rel / np.sqrt(3),
        gradient_nt_per_m_per_a=grad,
    )
