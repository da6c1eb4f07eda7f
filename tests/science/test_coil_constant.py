"""Coil constant (SCIENCE §1): eq. 20, least squares, sequences, budgets vs the thesis."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from gausslab.science.coil_constant import (
    analytic_sensitivities,
    coil_constant_budget,
    coil_constant_model,
    coil_constant_readings_model,
    constant_from_two_currents,
    constant_least_squares,
    effective_sample_size,
    solve_coil_constant_sequence,
)
from gausslab.science.gum import evaluate_budget, sensitivity_coefficients
from gausslab.science.measurement import Input, Magnetometer, MeasurementModel, Shunt, Voltmeter

# Thesis Table 13 (PTB Braunbek): currents in A, fields in nT (printed in µT to 10 nT)
PTB_TABLE13 = {
    "X": ((0.95, -0.95), (77_650.0, 52_020.0)),
    "Y": ((0.95, -0.95), (67_020.0, 67_020.0)),
    "Z": ((1.0, -0.2), (96_960.0, 40_170.0)),
}
PTB_TABLE14 = {"X": 46_498.16, "Y": 48_143.03, "Z": 49_848.24}  # nT/A
PTB_AMBIENT_NT = 49_160.0  # thesis 3.5
PTB_TABLE12_AMBIENT = {"X": 18_800.0, "Y": 0.0, "Z": 45_400.0}  # N-S, E-W, vertical, nT


def field_magnitude(*, current_a, constant_nt_per_a, along_axis_nt, ambient_nt):
    """Eq. 17: |B_E + S*I*a| with the ambient component along the axis given."""
    i = np.asarray(current_a, dtype=float)
    perp = math.sqrt(ambient_nt**2 - along_axis_nt**2)
    return np.hypot(i * constant_nt_per_a + along_axis_nt, perp)


# -- reference results -------------------------------------------------------------------------
@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
def test_ptb_table13_reproduces_table14_with_stated_ambient(axis):
    (i1, i2), (b1, b2) = PTB_TABLE13[axis]
    s = constant_from_two_currents(current1_a=i1, current2_a=i2, field1_nt=b1, field2_nt=b2,
                                   ambient_nt=PTB_AMBIENT_NT)
    # Table 13 fields are rounded to 10 nT: agreement to ~0.5 %, not ppm (SCIENCE §1)
    assert_allclose(s, PTB_TABLE14[axis], rtol=5e-3)


def test_ptb_ambient_from_table12_components_matches_stated_magnitude_and_table14():
    ambient = math.hypot(PTB_TABLE12_AMBIENT["X"], PTB_TABLE12_AMBIENT["Z"])
    assert_allclose(ambient, PTB_AMBIENT_NT, rtol=1e-3)  # 49 139 vs 49 160 nT
    s = {axis: constant_from_two_currents(current1_a=i[0], current2_a=i[1], field1_nt=b[0],
                                          field2_nt=b[1], ambient_nt=ambient)
         for axis, (i, b) in PTB_TABLE13.items()}
    assert_allclose(s["X"], PTB_TABLE14["X"], rtol=1e-3)
    assert_allclose(s["Y"], PTB_TABLE14["Y"], rtol=5e-3)
    assert_allclose(s["Z"], PTB_TABLE14["Z"], rtol=1e-4)  # 5 ppm


@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
def test_ptb_data_imply_table12_ambient_components(axis):
    # b/(2S) = B_E*sin(eps) is the ambient component along the coil axis
    (i1, i2), (b1, b2) = PTB_TABLE13[axis]
    fit = constant_least_squares(current_a=[i1, i2], field_nt=[b1, b2], ambient_nt=PTB_AMBIENT_NT)
    assert abs(fit.ambient_along_axis_nt - PTB_TABLE12_AMBIENT[axis]) < 0.005 * PTB_AMBIENT_NT


def test_pruhonice_table10_type_b_from_table5_inputs():
    """Table 5 inputs, Table 9 ambient components -> Table 10 type B uncertainty.

    The thesis's analytic figure for the E-W coil h (no ambient component along its
    axis, so the geometry is fully known) is reproduced when the two current readings
    share one ammeter error proportional to the reading (same meter, same range): a
    common gain error g with u(g) = u(I)/I.  Independent current errors would give
    651 ppm instead of 792 ppm.
    """
    table10_ppm = {"H": 688, "h": 792, "Z": 710}
    table5 = {"H": (0.6135, 746e-6), "h": (1.0007, 1100e-6), "Z": (0.7051, 753e-6)}
    constants = {"H": 56_929.0, "h": 19_311.0, "Z": 37_121.0}
    along = {"H": 20_300.0, "h": 0.0, "Z": 44_100.0}
    ambient = math.hypot(20_300.0, 44_100.0)
    got = {}
    for coil, (current, half_width) in table5.items():
        b1, b2 = field_magnitude(current_a=[current, -current], constant_nt_per_a=constants[coil],
                                 along_axis_nt=along[coil], ambient_nt=ambient)
        inputs = (
            Input.rectangular("g", 0.0, half_width=half_width / current),
            Input.rectangular("B1", b1, half_width=5.0),
            Input.rectangular("B2", b2, half_width=5.0),
            Input.rectangular("B_E", ambient, half_width=5.0),
        )

        def model_function(v, current=current):
            return constant_from_two_currents_complex(
                current * (1 + v["g"]), -current * (1 + v["g"]), v["B1"], v["B2"], v["B_E"])

        budget = evaluate_budget(model=MeasurementModel("S", "nT/A", inputs, model_function))
        assert_allclose(budget.estimate, constants[coil], rtol=1e-12)
        got[coil] = 1e6 * budget.combined_standard_uncertainty / budget.estimate
    assert_allclose(got["h"], table10_ppm["h"], rtol=0.01)
    # H and Z depend on the real ambient components, which Table 9 gives only roughly
    assert_allclose(got["H"], table10_ppm["H"], rtol=0.08)
    assert_allclose(got["Z"], table10_ppm["Z"], rtol=0.08)


def constant_from_two_currents_complex(i1, i2, b1, b2, be):
    return np.sqrt((i1 * b2**2 - i2 * b1**2 - (i1 - i2) * be**2) / (i1 * i2 * (i2 - i1)))


# -- closed form, least squares, derivatives --------------------------------------------------
def test_closed_form_inverts_forward_model_and_broadcasts():
    s_true = np.array([46_498.16, 8_506.3, 37_121.0])
    i1, i2 = np.array([0.95, 2.0, 0.7]), np.array([-0.95, -1.5, -0.2])
    along = np.array([18_800.0, -3_000.0, 44_100.0])
    ambient = 49_000.0
    b1 = np.hypot(i1 * s_true + along, np.sqrt(ambient**2 - along**2))
    b2 = np.hypot(i2 * s_true + along, np.sqrt(ambient**2 - along**2))
    s = constant_from_two_currents(current1_a=i1, current2_a=i2, field1_nt=b1, field2_nt=b2,
                                   ambient_nt=ambient)
    assert s.shape == (3,)
    assert_allclose(s, s_true, rtol=1e-12)


def test_least_squares_equals_closed_form_for_two_levels_and_recovers_many_levels():
    (i1, i2), (b1, b2) = PTB_TABLE13["Z"]
    fit = constant_least_squares(current_a=[i1, i2], field_nt=[b1, b2], ambient_nt=PTB_AMBIENT_NT)
    closed = constant_from_two_currents(current1_a=i1, current2_a=i2, field1_nt=b1, field2_nt=b2,
                                        ambient_nt=PTB_AMBIENT_NT)
    assert_allclose(fit.constant_nt_per_a, closed, rtol=1e-12)
    assert fit.residual_rms_nt < 1e-6  # exactly determined

    currents = np.array([-1.0, -0.5, 0.5, 1.0, 1.5])
    ambient = 49_160.0 + 0.3 * np.arange(5)  # per-step ambient
    fields = np.array([field_magnitude(current_a=i, constant_nt_per_a=46_500.0,
                                       along_axis_nt=18_800.0, ambient_nt=e)
                       for i, e in zip(currents, ambient)])
    fit = constant_least_squares(current_a=currents, field_nt=fields, ambient_nt=ambient)
    assert_allclose(fit.constant_nt_per_a, 46_500.0, rtol=1e-10)
    assert_allclose(fit.ambient_along_axis_nt, 18_800.0, rtol=1e-8)
    assert fit.residual_rms_nt < 1e-5


@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
def test_analytic_derivatives_match_complex_step_and_central_differences(axis):
    (i1, i2), (b1, b2) = PTB_TABLE13[axis]
    args = {"current1_a": i1, "current2_a": i2, "field1_nt": b1, "field2_nt": b2, "ambient_nt": PTB_AMBIENT_NT}
    analytic = analytic_sensitivities(**args)
    x = {"I1": i1, "I2": i2, "B1": b1, "B2": b2, "B_E": PTB_AMBIENT_NT}
    names = list(x)

    def f(v):
        return constant_from_two_currents_complex(v["I1"], v["I2"], v["B1"], v["B2"], v["B_E"])

    model = MeasurementModel("S", "nT/A", tuple(Input.normal(n, x[n], standard_uncertainty=1e-3 * abs(x[n]))
                                                for n in names), f)
    complex_step = sensitivity_coefficients(model=model)
    for j, name in enumerate(names):
        h = 1e-6 * abs(x[name])
        up, down = dict(x), dict(x)
        up[name] += h
        down[name] -= h
        central = (f(up) - f(down)) / (2 * h)
        assert_allclose(analytic[name], complex_step[j], rtol=1e-10, err_msg=name)
        assert_allclose(analytic[name], central, rtol=1e-5, err_msg=name)
    # the derivative the thesis omits (dS/dB1) is not negligible: ~0.9 nT/A per nT at PTB X
    if axis == "X":
        assert abs(analytic["B1"]) > 0.5


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"current1_a": 1.0, "current2_a": 1.0, "field1_nt": 6e4, "field2_nt": 6e4, "ambient_nt": 5e4}, "differ"),
        ({"current1_a": 0.0, "current2_a": -1.0, "field1_nt": 6e4, "field2_nt": 6e4, "ambient_nt": 5e4}, "non-zero"),
        ({"current1_a": 1.0, "current2_a": -1.0, "field1_nt": float("nan"), "field2_nt": 6e4, "ambient_nt": 5e4}, "NaN"),
        # both fields below the ambient: B^2 - B_E^2 < 0 for +I and -I, S^2 < 0
        ({"current1_a": 1.0, "current2_a": -1.0, "field1_nt": 4e4, "field2_nt": 4.5e4, "ambient_nt": 5e4}, "S\\^2"),
    ],
)
def test_closed_form_rejects_bad_input_with_a_precise_message(kwargs, message):
    with pytest.raises(ValueError, match=message):
        constant_from_two_currents(**kwargs)


# -- sequences ---------------------------------------------------------------------------------
def simulate_sequence(*, repetitions=50, constant=46_498.0, currents=(0.95, -0.95), along=18_800.0,
                      ambient=49_160.0, noise_nt=0.5, drift_nt_per_s=0.0, final_zero=True,
                      disturbance=None, seed=0, step_s=20.0, per_repetition_offset=None):
    """Table 8 sequence: zero, +I1, -I2 per repetition, steps of ``step_s``."""
    rng = np.random.default_rng(seed)
    rep, cur, t = [], [], []
    for r in range(repetitions):
        for c in (0.0, *currents):
            rep.append(r)
            cur.append(c)
            t.append(step_s * len(t) + step_s / 2)
    if final_zero:
        rep.append(repetitions)
        cur.append(0.0)
        t.append(step_s * len(t) + step_s / 2)
    t, cur, rep = np.array(t), np.array(cur), np.array(rep)
    ambient_t = ambient + drift_nt_per_s * t
    if disturbance is not None:  # (repetition, nT): ambient jumps at that repetition's I1 step
        r_bad, jump = disturbance
        ambient_t = ambient_t + jump * ((rep > r_bad) | ((rep == r_bad) & (cur != 0)))
    s = constant + (0.0 if per_repetition_offset is None else per_repetition_offset[rep % repetitions])
    perp = np.sqrt(ambient_t**2 - along**2)  # ambient changes perpendicular to the axis
    field = np.hypot(cur * s + along, perp) + rng.normal(0, noise_nt, t.size)
    return {"step_repetition": rep, "step_current_a": cur, "step_field_nt": field, "step_time_s": t}


def test_sequence_recovers_constant_with_consistent_statistics():
    seq = simulate_sequence(repetitions=60, noise_nt=0.5)
    res = solve_coil_constant_sequence(**seq)
    assert res.n == 60 and res.excluded == ()
    assert res.per_repetition_nt_per_a.shape == (60,)
    assert abs(res.constant_nt_per_a - 46_498.0) < 4 * res.std_error_nt_per_a
    assert_allclose(res.std_error_nt_per_a, res.std_dev_nt_per_a / math.sqrt(60))
    # per repetition S from the same three readings as eq. 20
    reps = seq["step_repetition"]
    first = reps == 0
    b0, b1, b2 = seq["step_field_nt"][first]
    b_after = seq["step_field_nt"][reps == 1][0]
    # ambient at the excitation steps interpolated between zero steps at t=10 and t=70
    be1, be2 = b0 + (b_after - b0) * (20 / 60), b0 + (b_after - b0) * (40 / 60)
    fit = constant_least_squares(current_a=[0.95, -0.95], field_nt=[b1, b2], ambient_nt=[be1, be2])
    assert_allclose(res.per_repetition_nt_per_a[0], fit.constant_nt_per_a, rtol=1e-12)
    # type A from the simulation noise: dS/dB ~ B/(S*I*(I2-I1)), ~1.3 nT/A per nT of noise
    assert 0.3 < res.std_dev_nt_per_a < 2.0
    assert_allclose(res.ambient_along_axis_nt[:5], 18_800.0, rtol=2e-3)
    assert res.expanded_uncertainty_nt_per_a(2.0) == pytest.approx(2 * res.std_error_effective_nt_per_a)
    assert res.expanded_uncertainty_nt_per_a(2.0, of="set") == pytest.approx(2 * res.std_dev_nt_per_a)


def test_interpolated_ambient_removes_linear_drift_bias():
    # 0.05 nT/s drift: 1-2 nT between the zero step and the excitation steps
    seq = simulate_sequence(noise_nt=0.0, drift_nt_per_s=0.05)
    res = solve_coil_constant_sequence(**seq)
    assert_allclose(res.constant_nt_per_a, 46_498.0, rtol=1e-9)
    # holding the zero-step value instead biases every repetition the same way
    b = seq["step_field_nt"][:3]
    held = constant_from_two_currents(current1_a=0.95, current2_a=-0.95, field1_nt=b[1],
                                      field2_nt=b[2], ambient_nt=b[0])
    assert abs(held - 46_498.0) > 1.0


def test_drift_rejection_excludes_disturbed_repetition_with_reason():
    seq = simulate_sequence(disturbance=(17, 25.0), noise_nt=0.3)
    kept = solve_coil_constant_sequence(**seq)
    assert kept.excluded == ()
    assert abs(kept.per_repetition_nt_per_a[17] - 46_498.0) > 10  # the disturbance biases it
    res = solve_coil_constant_sequence(**seq, drift_limit_nt=5.0)
    assert [r for r, _ in res.excluded] == [17]
    assert "ambient changed by" in res.excluded[0][1] and "limit 5" in res.excluded[0][1]
    assert np.isnan(res.per_repetition_nt_per_a[17]) and res.n == 49
    assert abs(res.constant_nt_per_a - 46_498.0) < 4 * res.std_error_nt_per_a


def test_sequence_without_final_zero_step_is_solved_and_says_so():
    res = solve_coil_constant_sequence(**simulate_sequence(final_zero=False, repetitions=10))
    assert res.n == 10
    assert any("repetition 9: no zero step after" in note for note in res.notes)
    assert np.isnan(res.ambient_drift_nt[9]) and np.isfinite(res.ambient_drift_nt[8])


def test_sequence_rejects_malformed_input():
    seq = simulate_sequence(repetitions=3)
    with pytest.raises(ValueError, match="no zero-current step"):
        solve_coil_constant_sequence(**{**seq, "step_current_a": seq["step_current_a"] + 0.5})
    with pytest.raises(ValueError, match="strictly increasing"):
        solve_coil_constant_sequence(**{**seq, "step_time_s": seq["step_time_s"][::-1]})
    with pytest.raises(ValueError, match="NaN"):
        bad = seq["step_field_nt"].copy()
        bad[4] = np.nan
        solve_coil_constant_sequence(**{**seq, "step_field_nt": bad})
    with pytest.raises(ValueError, match="no usable repetition"):
        equal = np.where(seq["step_current_a"] != 0, 0.95, 0.0)
        solve_coil_constant_sequence(**{**seq, "step_current_a": equal})


def test_effective_n_for_autocorrelated_repetitions():
    rng = np.random.default_rng(3)
    independent = rng.normal(size=400)
    n_eff, r1 = effective_sample_size(values=independent)
    assert n_eff > 0.8 * 400 and abs(r1) < 0.15
    ar = np.zeros(400)
    for k in range(1, 400):  # AR(1), rho = 0.8: n_eff ~ n*(0.2/1.8) ~ 44
        ar[k] = 0.8 * ar[k - 1] + rng.normal()
    n_eff, r1 = effective_sample_size(values=ar)
    assert 0.65 < r1 < 0.9 and 20 < n_eff < 90

    offsets = 3.0 * np.sin(np.arange(60) / 8.0)  # slow drift of the constant (Figs 24-26)
    res = solve_coil_constant_sequence(**simulate_sequence(repetitions=60, per_repetition_offset=offsets))
    assert res.n_effective < 0.3 * res.n
    assert res.std_error_effective_nt_per_a > 1.8 * res.std_error_nt_per_a
    assert any("autocorrelated" in note for note in res.notes)


# -- budget at the measurement chain ------------------------------------------------------------
PTB_SHUNT = Shunt(resistance_ohm=1.0003175, expanded_uncertainty_ohm=1e-6)
PTB_MAGNETOMETER = Magnetometer(accuracy_nt=0.1, ambient_stability_nt=2.0)


def ptb_x_model(**kwargs):
    return coil_constant_model(
        voltage1_v=0.95 * PTB_SHUNT.resistance_ohm, voltage2_v=-0.95 * PTB_SHUNT.resistance_ohm,
        shunt=PTB_SHUNT, voltmeter=Voltmeter(), field1_nt=77_650.0, field2_nt=52_020.0,
        ambient_nt=PTB_AMBIENT_NT, magnetometer=PTB_MAGNETOMETER, **kwargs)


def test_chain_budget_estimate_and_shunt_sensitivity():
    budget = coil_constant_budget(
        voltage1_v=0.95 * PTB_SHUNT.resistance_ohm, voltage2_v=-0.95 * PTB_SHUNT.resistance_ohm,
        shunt=PTB_SHUNT, voltmeter=Voltmeter(), field1_nt=77_650.0, field2_nt=52_020.0,
        ambient_nt=PTB_AMBIENT_NT, magnetometer=PTB_MAGNETOMETER)
    rows = {row.quantity: row for row in budget.rows}
    assert_allclose(budget.estimate, 46_496.01, rtol=1e-6)
    # S is proportional to R (I = V/R): dS/dR = S/R exactly
    assert_allclose(rows["R"].sensitivity, budget.estimate / PTB_SHUNT.resistance_ohm, rtol=1e-9)
    assert_allclose(rows["R"].standard_uncertainty, 0.5e-6)
    assert_allclose(rows["B1"].standard_uncertainty, 2 / math.sqrt(3))
    assert_allclose(sum(row.share for row in budget.rows), 1.0)
    # shunt 0.5 ppm, voltmeter ~4 ppm, fields 2 nT rect ~ 40 ppm: the ambient dominates
    assert 30e-6 < budget.combined_standard_uncertainty / budget.estimate < 50e-6
    assert max(budget.rows, key=lambda r: r.share).quantity == "B_E"


def test_shared_voltmeter_gain_propagates_in_full_while_independent_errors_partly_cancel():
    shared = evaluate_budget(model=ptb_x_model(voltmeter_errors="shared"))
    rows = {row.quantity: row for row in shared.rows}
    # a common gain error scales both currents: S*(1+g) = const, so dS/dg = -S
    assert_allclose(rows["DVM_gain"].sensitivity, -shared.estimate, rtol=1e-9)
    independent = evaluate_budget(model=ptb_x_model())
    u_v = math.hypot(*(r.contribution for r in independent.rows if r.quantity in ("V1", "V2")))
    u_gain = rows["DVM_gain"].contribution
    assert u_v < u_gain  # independent readings: partial averaging


def test_repeatability_row_adds_type_a_with_degrees_of_freedom():
    budget = evaluate_budget(model=ptb_x_model(repeatability_nt_per_a=1.5, repeatability_dof=9))
    row = {r.quantity: r for r in budget.rows}["S_rep"]
    assert row.uncertainty_type == "A" and row.degrees_of_freedom == 9 and row.sensitivity == 1.0
    # Welch–Satterthwaite: u_c^4 / (u_A^4 / 9)
    assert_allclose(budget.effective_degrees_of_freedom,
                    budget.combined_standard_uncertainty**4 / (1.5**4 / 9), rtol=1e-12)
    assert budget.coverage_factor() > 1.96


def test_chain_model_refuses_fields_the_model_cannot_produce():
    with pytest.raises(ValueError, match="S\\^2"):
        coil_constant_model(voltage1_v=0.95, voltage2_v=-0.95, shunt=PTB_SHUNT, voltmeter=Voltmeter(),
                            field1_nt=40_000.0, field2_nt=45_000.0, ambient_nt=50_000.0,
                            magnetometer=PTB_MAGNETOMETER)


def test_readings_model_matches_least_squares_and_eq20_sensitivities():
    (i1, i2), (b1, b2) = PTB_TABLE13["X"]
    model = coil_constant_readings_model(current_a=[i1, i2], field_nt=[b1, b2], ambient_nt=PTB_AMBIENT_NT,
                                         current_u_a=5e-6, field_u_nt=1.0, ambient_u_nt=1.0)
    budget = evaluate_budget(model=model)
    analytic = analytic_sensitivities(current1_a=i1, current2_a=i2, field1_nt=b1, field2_nt=b2,
                                      ambient_nt=PTB_AMBIENT_NT)
    c = {row.quantity: row.sensitivity for row in budget.rows}
    assert_allclose([c["I0"], c["I1"], c["B0"], c["B1"], c["B_E"]],
                    [analytic[n] for n in ("I1", "I2", "B1", "B2", "B_E")], rtol=1e-9)
    currents, fields = [-1.0, -0.5, 0.5, 1.0], [52_000.0, 50_100.0, 59_800.0, 77_400.0]
    model = coil_constant_readings_model(current_a=currents, field_nt=fields, ambient_nt=PTB_AMBIENT_NT,
                                         current_u_a=5e-6, field_u_nt=1.0, ambient_u_nt=1.0)
    fit = constant_least_squares(current_a=currents, field_nt=fields, ambient_nt=PTB_AMBIENT_NT)
    assert_allclose(model.evaluate(), fit.constant_nt_per_a, rtol=1e-12)
