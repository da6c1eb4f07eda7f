"""GUM budgets (SCIENCE §6) checked against GTC and closed-form results."""

import math

import GTC
import numpy as np
import pytest
from GTC import reporting
from numpy.testing import assert_allclose

from gausslab.science.coil_constant import coil_constant_model
from gausslab.science.gum import (
    coverage_factor,
    evaluate_budget,
    implicit_sensitivities,
    sensitivity_coefficients,
    welch_satterthwaite,
)
from gausslab.science.measurement import Input, Magnetometer, MeasurementModel, Shunt, Voltmeter

SHUNT = Shunt(resistance_ohm=1.0003175, expanded_uncertainty_ohm=1e-6)
MAGNETOMETER = Magnetometer(accuracy_nt=0.1, ambient_stability_nt=2.0)


@pytest.mark.parametrize("voltmeter_errors", ["independent", "shared"])
def test_eq20_chain_budget_agrees_with_gtc(voltmeter_errors):
    model = coil_constant_model(
        voltage1_v=0.95 * 1.0003175, voltage2_v=-0.9503 * 1.0003175, shunt=SHUNT,
        voltmeter=Voltmeter(), field1_nt=77_650.0, field2_nt=52_020.0, ambient_nt=49_160.0,
        magnetometer=MAGNETOMETER, voltmeter_errors=voltmeter_errors,
        repeatability_nt_per_a=0.6, repeatability_dof=35)
    budget = evaluate_budget(model=model)

    # the same measurement equation built from GTC uncertain reals
    x = {inp.name: GTC.ureal(inp.estimate, inp.standard_uncertainty, df=inp.degrees_of_freedom,
                             label=inp.name) for inp in model.inputs}
    get = x.get
    gain, offset = get("DVM_gain", 0.0), get("DVM_offset_V", 0.0)
    i1 = (get("V1", 0.95 * 1.0003175) * (1 + gain) + offset) / x["R"]
    i2 = (get("V2", -0.9503 * 1.0003175) * (1 + gain) + offset) / x["R"]
    b1, b2, be = (x[n] + x["B_offset"] for n in ("B1", "B2", "B_E"))
    s = GTC.sqrt((i1 * b2**2 - i2 * b1**2 - (i1 - i2) * be**2) / (i1 * i2 * (i2 - i1))) + x["S_rep"]

    assert_allclose(budget.estimate, s.x, rtol=1e-14)
    assert_allclose(budget.combined_standard_uncertainty, s.u, rtol=1e-9)
    assert_allclose(budget.effective_degrees_of_freedom, s.df, rtol=1e-9)
    for row in budget.rows:
        assert_allclose(row.sensitivity, reporting.sensitivity(s, x[row.quantity]), rtol=1e-7,
                        atol=1e-12, err_msg=row.quantity)
        assert_allclose(row.contribution, abs(reporting.u_component(s, x[row.quantity])), rtol=1e-7,
                        atol=1e-12, err_msg=row.quantity)


def test_explicit_correlation_agrees_with_gtc_and_with_a_shared_input():
    def f(v):
        return v["x1"] * v["x2"] - v["x3"]

    inputs = (Input.normal("x1", 3.0, standard_uncertainty=0.1),
              Input.normal("x2", 2.0, standard_uncertainty=0.2),
              Input.normal("x3", 1.0, standard_uncertainty=0.3))
    r = np.array([[1.0, 0.6, -0.3], [0.6, 1.0, 0.0], [-0.3, 0.0, 1.0]])
    budget = evaluate_budget(model=MeasurementModel("y", "", inputs, f, correlation=r))

    g = [GTC.ureal(inp.estimate, inp.standard_uncertainty, independent=False) for inp in inputs]
    GTC.set_correlation(0.6, g[0], g[1])
    GTC.set_correlation(-0.3, g[0], g[2])
    y = g[0] * g[1] - g[2]
    assert_allclose(budget.combined_standard_uncertainty, y.u, rtol=1e-12)
    assert_allclose(sum(row.share for row in budget.rows), 1.0, rtol=1e-12)

    # a common error source as an input gives the same u as the correlation it implies
    # y = (a + o) - (b + o) with independent a, b, o: r(x1, x2) = u_o^2 / (u_x1 u_x2)
    shared = MeasurementModel("y", "", (Input.normal("a", 1.0, standard_uncertainty=0.3),
                                         Input.normal("b", 0.5, standard_uncertainty=0.4),
                                         Input.normal("o", 0.0, standard_uncertainty=0.5)),
                              lambda v: (v["a"] + v["o"]) * 2.0 - (v["b"] + v["o"]))
    u1, u2 = math.hypot(0.3, 0.5), math.hypot(0.4, 0.5)
    corr = MeasurementModel("y", "", (Input.normal("x1", 1.0, standard_uncertainty=u1),
                                       Input.normal("x2", 0.5, standard_uncertainty=u2)),
                            lambda v: 2.0 * v["x1"] - v["x2"],
                            correlation=np.array([[1, 0.25 / (u1 * u2)], [0.25 / (u1 * u2), 1]]))
    assert_allclose(evaluate_budget(model=shared).combined_standard_uncertainty,
                    evaluate_budget(model=corr).combined_standard_uncertainty, rtol=1e-12)


def test_standard_uncertainty_of_each_distribution_and_sampling():
    rng = np.random.default_rng(11)
    cases = [
        (Input.normal("n", 1.0, expanded_uncertainty=0.4, k=2.0), 0.2),
        (Input.rectangular("r", 1.0, half_width=0.3), 0.3 / math.sqrt(3)),
        (Input.triangular("t", 1.0, half_width=0.3), 0.3 / math.sqrt(6)),
        (Input.arcsine("a", 1.0, half_width=0.3), 0.3 / math.sqrt(2)),
        (Input.type_a("s", 1.0, standard_error=0.1, degrees_of_freedom=9), 0.1),
    ]
    for inp, u in cases:
        assert_allclose(inp.standard_uncertainty, u, rtol=1e-15, err_msg=inp.name)
        x = inp.sample(rng=rng, size=400_000)
        # JCGM 101 6.4.9: the scaled t has std s/sqrt(n)*sqrt(nu/(nu-2))
        expected = u * math.sqrt(9 / 7) if inp.distribution == "t" else u
        assert_allclose(x.std(), expected, rtol=5e-3, err_msg=inp.name)
        assert_allclose(x.mean(), 1.0, atol=5 * expected / math.sqrt(x.size))
        if inp.distribution in ("rectangular", "triangular", "arcsine"):
            assert x.min() >= 0.7 and x.max() <= 1.3


def test_coverage_factor_and_welch_satterthwaite():
    assert_allclose(coverage_factor(p=0.95), 1.959964, rtol=1e-6)
    assert_allclose(coverage_factor(p=0.95, degrees_of_freedom=10), 2.228139, rtol=1e-6)
    assert_allclose(coverage_factor(p=0.9545, degrees_of_freedom=math.inf), 2.0, rtol=2e-4)
    # two equal contributions, one with nu = 4: nu_eff = (2 u^2)^2 / (u^4 / 4) = 16
    assert_allclose(welch_satterthwaite(contributions=np.array([1.0, 1.0]),
                                        degrees_of_freedom=np.array([4.0, math.inf])), 16.0)
    assert welch_satterthwaite(contributions=np.array([1.0]), degrees_of_freedom=np.array([math.inf])) \
        == math.inf


def test_complex_step_is_exact_and_refuses_non_analytic_models():
    model = MeasurementModel("y", "", (Input.normal("x", 0.7, standard_uncertainty=0.1),
                                       Input.normal("z", 2.0, standard_uncertainty=0.1)),
                             lambda v: np.sin(v["x"]) * np.exp(v["z"]))
    c = sensitivity_coefficients(model=model)
    assert_allclose(c, [math.cos(0.7) * math.exp(2.0), math.sin(0.7) * math.exp(2.0)], rtol=1e-15)
    assert_allclose(sensitivity_coefficients(model=model, method="central"), c, rtol=1e-8)
    absolute = MeasurementModel("y", "", (Input.normal("x", 0.7, standard_uncertainty=0.1),),
                                lambda v: np.abs(v["x"]))
    with pytest.raises(ValueError, match="central"):
        sensitivity_coefficients(model=absolute)


def test_implicit_sensitivities_equal_the_linear_least_squares_operator():
    rng = np.random.default_rng(5)
    design = rng.normal(size=(7, 3))
    # r(theta, x) = design @ theta - x  =>  theta*(x) = pinv(design) @ x
    d = implicit_sensitivities(jacobian_parameters=design, jacobian_inputs=-np.eye(7))
    assert_allclose(d, np.linalg.pinv(design), rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError, match="rank deficient"):
        implicit_sensitivities(jacobian_parameters=np.column_stack([design[:, 0], design[:, 0]]),
                               jacobian_inputs=-np.eye(7))


def test_input_and_model_validation():
    with pytest.raises(ValueError, match="exactly one"):
        Input.normal("x", 1.0)
    with pytest.raises(ValueError, match=">= 0"):
        Input.rectangular("x", 1.0, half_width=-1.0)
    with pytest.raises(ValueError, match="unique"):
        MeasurementModel("y", "", (Input.normal("x", 1, standard_uncertainty=1),) * 2, lambda v: v["x"])
    with pytest.raises(ValueError, match="semi-definite"):
        MeasurementModel("y", "", tuple(Input.normal(n, 1, standard_uncertainty=1) for n in "abc"),
                         lambda v: v["a"],
                         correlation=np.array([[1, 0.9, -0.9], [0.9, 1, 0.9], [-0.9, 0.9, 1]]))


@pytest.mark.parametrize(("dof", "k", "basis"), [
    (math.inf, 2.0, "normal"), (50, 2.0, "normal"),
    (49, 2.05, "t-distribution"), (19, 2.14, "t-distribution"), (5, 2.65, "t-distribution"),
])
def test_certificate_coverage_factor(dof, k, basis):
    from gausslab.science.gum import certificate_coverage_factor

    stated = certificate_coverage_factor(degrees_of_freedom=dof)
    assert stated.k == k and basis in stated.basis


def test_the_stated_coverage_says_large_degrees_of_freedom_plainly():
    from gausslab.science.gum import certificate_coverage_factor

    assert "effective degrees of freedom above 10 000" in certificate_coverage_factor(
        degrees_of_freedom=3_783_648_341.5).basis
    assert "effective degrees of freedom 812)" in certificate_coverage_factor(
        degrees_of_freedom=812.4).basis
    # k for ν = 6 at p = 95.45 %: 2.52 (GUM Table G.2)
    assert "k = 2.52 from the t-distribution with 6.0 effective" in certificate_coverage_factor(
        degrees_of_freedom=6.0).basis
