"""Coil systems and homogeneity (SCIENCE.md §8; thesis Tables 1–3)."""

import magpylib as magpy
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.constants import mu_0

from gausslab.science import homogeneity as hg

ALL_SYSTEMS = [
    hg.helmholtz(radius_m=0.5, turns=20),
    hg.square_helmholtz(side_m=1.2, turns=7),
    hg.maxwell(radius_m=0.8),
    hg.braunbek(radius_m=1.5),
    hg.lee_whiting(radius_m=0.6),
    hg.merritt_3(side_m=1.0),
    hg.merritt_4(side_m=1.0),
    hg.alldred_scollar(side_m=1.0),
    hg.rubens(side_m=1.0),
]


def magpylib_field_nt(system, points):
    """Reference field from magpylib 6 (SI: m, A, T), rescaled to μ0 = 4π·1e-7 exactly.

    magpylib uses scipy's CODATA μ0, 1.3e-10 below 4π·1e-7; SCIENCE.md fixes μ0/4π = 100 nT·m/A.
    """
    sources = []
    for loop in system.loops:
        if loop.shape == "circle":
            sources.append(magpy.current.Circle(current=loop.turns, diameter=2 * loop.size_m,
                                                position=(0, 0, loop.z_m)))
        else:
            h, z = loop.size_m / 2, loop.z_m
            vertices = [(-h, -h, z), (h, -h, z), (h, h, z), (-h, h, z), (-h, -h, z)]
            sources.append(magpy.current.Polyline(current=loop.turns, vertices=vertices))
    return magpy.Collection(*sources).getB(points) * 1e9 * (4e-7 * np.pi / mu_0)


def axial_deviation(system, z_over_r):
    z = np.asarray(z_over_r, dtype=float) * system.reference_m
    b = hg.field_nt(system=system, points_m=np.column_stack([0 * z, 0 * z, z]))
    return b[:, 2] / hg.center_field_nt_per_a(system=system) - 1


def radial_deviation(system, rho_over_r):
    x = np.asarray(rho_over_r, dtype=float) * system.reference_m
    b = hg.field_nt(system=system, points_m=np.column_stack([x, 0 * x, 0 * x]))
    return b[:, 2] / hg.center_field_nt_per_a(system=system) - 1


def order(system, z1=0.01, z2=0.02):
    """Leading power of the on-axis deviation between z1 and z2 (in units of R)."""
    d = axial_deviation(system, [z1, z2])
    return np.log2(abs(d[1] / d[0])) / np.log2(z2 / z1)


# --- field values ----------------------------------------------------------------------------


@pytest.mark.parametrize("system", ALL_SYSTEMS, ids=lambda s: s.name)
def test_field_matches_magpylib(system):
    rng = np.random.default_rng(0)
    r = system.reference_m
    points = np.vstack([
        rng.uniform(-1.5 * r, 1.5 * r, (400, 3)),  # inside and outside, off axis
        [[0, 0, 0], [1e-9 * r, 0, 0.3 * r], [0, 0, 2.5 * r], [0.2 * r, 0.1 * r, 0]],
    ])
    ours = hg.field_nt(system=system, points_m=points)
    ref = magpylib_field_nt(system, points)
    err = np.linalg.norm(ours - ref, axis=1) / np.linalg.norm(ref, axis=1)
    assert err.max() < 1e-11, err.max()  # observed ≤ 1e-12


def test_field_shapes_and_current_scaling():
    s = hg.helmholtz(radius_m=1.0)
    grid = np.zeros((4, 5, 3))
    assert hg.field_nt(system=s, points_m=grid).shape == (4, 5, 3)
    assert_allclose(hg.field_nt(system=s, points_m=grid, current_a=2.5),
                    2.5 * hg.field_nt(system=s, points_m=grid))
    with pytest.raises(ValueError, match="last axis"):
        hg.field_nt(system=s, points_m=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="shape"):
        hg.Loop("triangle", 1.0, 0.0, 1.0)


def test_helmholtz_centre_field():
    n, r = 25, 0.75
    b0 = hg.center_field_nt_per_a(system=hg.helmholtz(radius_m=r, turns=n))
    assert_allclose(b0, (4 / 5) ** 1.5 * (4e-7 * np.pi) * n / r * 1e9, rtol=1e-13)


def test_helmholtz_fourth_order_axial_deviation():
    # B(z)/B(0) − 1 = −(144/125)(z/R)⁴ + O(z⁶): the 2nd derivative vanishes at the centre.
    z = np.array([0.005, 0.01, 0.02])
    assert_allclose(axial_deviation(hg.helmholtz(radius_m=1.3), z), -144 / 125 * z**4, rtol=2e-3)


def test_helmholtz_spacing_zeroes_the_second_derivative():
    def c2(separation_over_r, shape="circle", size=1.0):
        s = hg._system("pair", shape, [size, size],
                       [-separation_over_r / 2, separation_over_r / 2], [1, 1], 1.0)
        return axial_deviation(s, [1e-3])[0]

    assert c2(0.99) * c2(1.01) < 0  # circular: d = R
    assert c2(0.5435, "square", 1.0) * c2(0.5455, "square", 1.0) < 0  # square: d = 0.5445·side


def test_maxwell_is_sixth_order_and_beats_helmholtz():
    assert_allclose(order(hg.maxwell(radius_m=1.0)), 6.0, atol=0.02)
    r_h = hg.homogeneous_radius_m(system=hg.helmholtz(radius_m=1.0), tolerance=1e-4)
    r_m = hg.homogeneous_radius_m(system=hg.maxwell(radius_m=1.0), tolerance=1e-4)
    assert r_m > 1.8 * r_h


def test_published_four_coil_spacings_are_the_free_ratio_optima():
    """Table 3's Lee-Whiting and Merritt spacings belong to the irrational ratios 2.2604 and
    2.3612 (which zero the 2nd, 4th and 6th derivatives); the integer ratios 9/4 and 26/11
    leave a small 2nd-order term."""
    designs = [  # shape, outer z/R, inner z/R, ampere-turn ratio (solved to 8 digits), R
        ("circle", 0.94073289, 0.24318598, 2.26044345, 1.0, hg.lee_whiting(radius_m=1.0)),
        ("square", 1.01098390, 0.25621303, 2.36119889, 1.0, hg.merritt_4(side_m=2.0)),
    ]
    for shape, z1, z2, ratio, r, published in designs:
        ideal = hg._system("ideal", shape, [2 * r if shape == "square" else r] * 4,
                           [-z1, -z2, z2, z1], [ratio, 1, 1, ratio], r)
        assert order(ideal, 0.08, 0.16) > 7.8  # 8th order (below 0.05 R the 8-digit c2 shows)
        z_pub = sorted(abs(loop.z_m) for loop in published.loops)[::2]
        assert_allclose(z_pub, [z2, z1], atol=1e-4)  # published = optimum to 4 digits
        assert_allclose(order(published, 0.01, 0.02), 2.0, atol=0.01)  # integer-ratio residual
        assert abs(axial_deviation(published, [0.1])[0]) < 3e-5


def test_merritt_3_and_braunbek_match_their_optima():
    # Merritt 3-coil 39/20 at 0.4106·side; Braunbek's thesis ratios are the optimum rounded.
    assert abs(axial_deviation(hg.merritt_3(side_m=2.0), [0.1])[0]) < 3e-7
    assert abs(axial_deviation(hg.braunbek(radius_m=1.0), [0.1])[0]) < 1e-6


def test_thesis_tables_1_and_2_single_coil_rows():
    # Columns r/R = 0.1, 0.2 and 0.3 (the table's header "0.8" is a misprint: the single-coil
    # row only fits 0.3; Table 2's "7.5·10⁻⁸" is 7.5·10⁻³).
    single = hg.CoilSystem("single", (hg.Loop("circle", 1.0, 0.0, 1.0),), 1.0)
    assert_allclose(axial_deviation(single, [0.1, 0.2, 0.3]), [-1.5e-2, -6e-2, -1.2e-1], rtol=0.06)
    assert_allclose(radial_deviation(single, [0.1, 0.2, 0.3]), [7.5e-3, 3e-2, 7e-2], rtol=0.06)


def test_thesis_table_3_homogeneity_at_a_tenth_of_the_radius():
    assert_allclose(-axial_deviation(hg.helmholtz(radius_m=1.0), [0.1])[0], 1.1e-4, rtol=0.05)
    # Lee-Whiting (FEM, 2.67e-5 axial / 1.34e-5 radial) — the exact field gives 2.4e-5 / 1.2e-5.
    lw = hg.lee_whiting(radius_m=1.0)
    assert_allclose(-axial_deviation(lw, [0.1])[0], 2.67e-5, rtol=0.15)
    assert_allclose(radial_deviation(lw, [0.1])[0], 1.34e-5, rtol=0.15)


# --- homogeneous region ----------------------------------------------------------------------


def test_homogeneous_radius_of_helmholtz_follows_the_fourth_order_term():
    tol = 1e-4
    r = hg.homogeneous_radius_m(system=hg.helmholtz(radius_m=2.0), tolerance=tol)
    # Worst direction is the axis: (144/125)(r/R)⁴ = tol, plus a small 6th-order correction.
    assert_allclose(r / 2.0, (tol * 125 / 144) ** 0.25, rtol=0.01)
    pts = r * hg._octant_directions(400)
    assert hg.relative_deviation(system=hg.helmholtz(radius_m=2.0), points_m=pts).max() <= tol
    assert hg.relative_deviation(system=hg.helmholtz(radius_m=2.0),
                                 points_m=[[0, 0, 1.01 * r]])[0] > tol


def test_ranking_of_coil_systems_by_homogeneous_volume():
    radius = {s.name: hg.homogeneous_radius_m(system=s) / s.reference_m for s in ALL_SYSTEMS}
    assert radius["Helmholtz"] < radius["Maxwell"] < radius["Braunbek"]
    assert radius["square Helmholtz"] < radius["Merritt 3-coil"] < radius["Merritt 4-coil"]
    cube_h = hg.homogeneous_cube_half_side_m(system=hg.helmholtz(radius_m=1.0))
    assert cube_h < radius["Helmholtz"] and cube_h > radius["Helmholtz"] / np.sqrt(3)


def test_field_map_volume_within_tolerance():
    s = hg.helmholtz(radius_m=1.0)
    axis = np.linspace(-0.3, 0.3, 61)
    fmap = hg.field_map(system=s, x_m=axis, y_m=axis, z_m=axis)
    assert fmap.field_nt.shape == (61, 61, 61, 3) and fmap.deviation[30, 30, 30] == 0
    r = hg.homogeneous_radius_m(system=s, tolerance=1e-3)
    volume = fmap.volume_within_m3(tolerance=1e-3)
    assert volume > 4 / 3 * np.pi * (r - 0.01) ** 3  # contains the sphere (minus one cell)
    assert volume < fmap.volume_within_m3(tolerance=1e-2) < 0.6**3


def test_sensor_volume_variation_and_gradient():
    s = hg.helmholtz(radius_m=1.0, turns=10)
    h = 0.02
    at_centre = hg.sensor_volume_variation(system=s, half_size_m=h)
    corner = hg.relative_deviation(system=s, points_m=[[h, h, h]])[0]
    assert at_centre.max_relative_deviation >= corner
    assert at_centre.max_relative_deviation <= 144 / 125 * 1.1 * (np.sqrt(3) * h) ** 4
    assert_allclose(at_centre.u_relative, at_centre.max_relative_deviation / np.sqrt(3))
    b0 = hg.center_field_nt_per_a(system=s)
    assert np.abs(at_centre.gradient_nt_per_m_per_a).max() < 1e-6 * b0

    z0 = 0.1
    off = hg.sensor_volume_variation(system=s, half_size_m=[h, h, h], center_m=[0, 0, z0])
    g = off.gradient_nt_per_m_per_a
    # ∂B_z/∂z from the on-axis formula B = Σ μ0NIa²/(2(a² + (z − z_l)²)^{3/2}).
    dbz = sum(-1.5 * 4e2 * np.pi * 10 * (z0 - zl) / (1 + (z0 - zl) ** 2) ** 2.5 for zl in (-.5, .5))
    assert_allclose(g[2, 2], dbz, rtol=1e-6)
    assert_allclose(np.trace(g), 0.0, atol=1e-6 * abs(dbz))  # div B = 0
    assert_allclose(g, g.T, atol=1e-6 * abs(dbz))  # curl B = 0 in free space
    assert off.max_relative_deviation > at_centre.max_relative_deviation
