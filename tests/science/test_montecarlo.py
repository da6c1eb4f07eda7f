"""Monte Carlo propagation (SCIENCE §7, JCGM 101)."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import optimize, stats

from gausslab.science import montecarlo as mc
from gausslab.science.coil_constant import coil_constant_model
from gausslab.science.gum import evaluate_budget
from gausslab.science.measurement import Input, Magnetometer, MeasurementModel, Shunt, Voltmeter


def linear_model():
    inputs = (Input.normal("x1", 1.0, standard_uncertainty=0.3),
              Input.normal("x2", 2.0, standard_uncertainty=0.4))
    return MeasurementModel("y", "", inputs, lambda v: 2.0 * v["x1"] - v["x2"])


def test_numerical_tolerance_is_half_unit_of_last_significant_digit():
    assert mc.numerical_tolerance(standard_uncertainty=0.0046, n_dig=2) == pytest.approx(5e-5)
    assert mc.numerical_tolerance(standard_uncertainty=1.875, n_dig=2) == pytest.approx(0.05)
    assert mc.numerical_tolerance(standard_uncertainty=36.0, n_dig=1) == pytest.approx(5.0)
    assert mc.numerical_tolerance(standard_uncertainty=9.97, n_dig=2) == pytest.approx(0.5)  # rounds to 10


def test_linear_gaussian_model_matches_the_analytic_distribution():
    res = mc.run(model=linear_model(), trials=400_000, seed=1)
    u = math.hypot(0.6, 0.4)
    assert res.trials == 400_000 and res.failed == 0 and res.seed == 1
    assert_allclose(res.mean, 0.0, atol=4 * u / math.sqrt(res.trials))
    assert_allclose(res.standard_uncertainty, u, rtol=4 / math.sqrt(2 * res.trials))
    half = 1.959964 * u
    assert_allclose(res.interval, (-half, half), atol=0.01 * u)
    # the shortest interval's location converges slowly (~M^(-1/3)) where the width is flat
    assert_allclose(res.shortest_interval, (-half, half), atol=0.05 * u)
    lo, hi = res.shortest_interval
    assert hi - lo <= res.interval[1] - res.interval[0]
    assert_allclose(hi - lo, 2 * half, rtol=5e-3)
    assert res.histogram_counts.sum() == res.trials
    assert "gausslab" in res.software_version


def test_sum_of_two_rectangulars_gives_the_triangular_interval():
    inputs = (Input.rectangular("a", 0.0, half_width=1.0), Input.rectangular("b", 0.0, half_width=1.0))
    res = mc.run(model=MeasurementModel("y", "", inputs, lambda v: v["a"] + v["b"]),
                 trials=400_000, seed=2)
    half = 2.0 * (1 - math.sqrt(0.05))  # triangular on (-2, 2)
    assert_allclose(res.interval, (-half, half), atol=0.01)
    assert_allclose(res.standard_uncertainty, 2 / math.sqrt(6), rtol=5e-3)


def test_shortest_interval_of_a_skewed_output_matches_the_exact_one():
    sigma = 0.5
    model = MeasurementModel("y", "", (Input.normal("x", 0.0, standard_uncertainty=sigma),),
                             lambda v: np.exp(v["x"]))
    res = mc.run(model=model, trials=1_000_000, seed=3)
    dist = stats.lognorm(s=sigma)
    # exact shortest 95 % interval of the lognormal: minimise the width over the lower tail mass
    t = optimize.minimize_scalar(lambda a: dist.ppf(a + 0.95) - dist.ppf(a), bounds=(1e-9, 0.05 - 1e-9),
                                 method="bounded", options={"xatol": 1e-10}).x
    assert_allclose(res.shortest_interval, (dist.ppf(t), dist.ppf(t + 0.95)), atol=0.01)
    assert_allclose(res.interval, dist.ppf([0.025, 0.975]), atol=0.01)
    width = lambda i: i[1] - i[0]
    assert width(res.shortest_interval) < width(res.interval) - 0.05


def test_seed_reproduces_and_is_recorded():
    a = mc.run(model=linear_model(), trials=50_000, seed=123)
    b = mc.run(model=linear_model(), trials=50_000, seed=123)
    c = mc.run(model=linear_model(), trials=50_000, seed=124)
    assert (a.mean, a.standard_uncertainty, a.interval) == (b.mean, b.standard_uncertainty, b.interval)
    assert a.mean != c.mean
    fresh = mc.run(model=linear_model(), trials=50_000)
    again = mc.run(model=linear_model(), trials=50_000, seed=fresh.seed)
    assert fresh.mean == again.mean


def test_chunks_merge_to_the_single_run_result_in_any_order():
    model = coil_constant_model(
        voltage1_v=0.95, voltage2_v=-0.95, shunt=Shunt(1.0, 1e-6), voltmeter=Voltmeter(),
        field1_nt=77_650.0, field2_nt=52_020.0, ambient_nt=49_160.0,
        magnetometer=Magnetometer(0.1, 2.0))
    single = mc.run(model=model, trials=250_000, seed=7, block_size=20_000)
    chunked = mc.run_chunked(model=model, trials=250_000, seed=7, block_size=20_000, chunk_blocks=4)
    assert chunked.trials == single.trials and not chunked.exact_quantiles
    assert_allclose(chunked.mean, single.mean, rtol=1e-13)
    assert_allclose(chunked.standard_uncertainty, single.standard_uncertainty, rtol=1e-10)
    # quantiles from the fine common histogram: agreement far below delta
    assert_allclose(chunked.interval, single.interval, atol=1e-3 * single.standard_uncertainty)
    assert_allclose(chunked.shortest_interval, single.shortest_interval,
                    atol=1e-2 * single.standard_uncertainty)

    edges = mc.histogram_edges(pilot=mc.evaluate_block(model=model, seed=7, block=0, size=20_000))
    parts = [mc.run_chunk(model=model, seed=7, first_block=b, n_blocks=n, edges=edges,
                          block_size=20_000, trials=t)
             for b, n, t in [(10, 3, 50_000), (0, 6, 120_000), (6, 4, 80_000)]]
    merged = mc.merge_chunks(parts[::-1])
    assert_allclose((merged.mean, merged.standard_uncertainty),
                    (chunked.mean, chunked.standard_uncertainty), rtol=1e-12)
    assert_allclose(merged.interval, chunked.interval, rtol=1e-14)
    with pytest.raises(ValueError, match="overlap"):
        mc.merge_chunks([parts[1], parts[1]])


def test_failed_trials_are_counted_not_dropped_silently():
    # sqrt of x ~ N(3, 1) fails for x < 0: P = Phi(-3) = 0.00135
    model = MeasurementModel("y", "", (Input.normal("x", 3.0, standard_uncertainty=1.0),),
                             lambda v: np.sqrt(np.where(v["x"] > 0, v["x"], np.nan)))
    res = mc.run(model=model, trials=1_000_000, seed=4)
    expected = stats.norm.cdf(-3) * 1_000_000
    assert abs(res.failed - expected) < 5 * math.sqrt(expected)
    chunked = mc.run_chunked(model=model, trials=1_000_000, seed=4)
    assert chunked.failed == res.failed


def test_adaptive_run_stops_at_two_significant_digits():
    model = linear_model()
    res = mc.run_adaptive(model=model, seed=5)
    u = math.hypot(0.6, 0.4)
    delta = mc.numerical_tolerance(standard_uncertainty=u, n_dig=2)
    assert res.adaptive_converged and res.trials % 10_000 == 0 and res.trials >= 100_000
    assert res.numerical_tolerance == pytest.approx(delta)
    assert abs(res.standard_uncertainty - u) <= delta
    assert abs(res.interval[1] - 1.959964 * u) <= 2 * delta
    capped = mc.run_adaptive(model=model, seed=5, max_trials=30_000, n_dig=4, min_batches=2)
    assert not capped.adaptive_converged and capped.trials == 30_000


def test_correlated_normal_inputs_are_sampled_with_their_correlation():
    inputs = (Input.normal("a", 0.0, standard_uncertainty=1.0),
              Input.normal("b", 5.0, standard_uncertainty=2.0),
              Input.rectangular("c", 0.0, half_width=1.0))
    r = np.array([[1.0, -0.7, 0.0], [-0.7, 1.0, 0.0], [0.0, 0.0, 1.0]])
    model = MeasurementModel("y", "", inputs, lambda v: v["a"] + v["b"], correlation=r)
    values = mc.sample_inputs(model=model, seed=0, block=0, size=200_000)
    assert_allclose(np.corrcoef(values["a"], values["b"])[0, 1], -0.7, atol=0.01)
    assert_allclose(values["b"].std(), 2.0, rtol=0.01)
    res = mc.run(model=model, trials=200_000, seed=1)
    gum = evaluate_budget(model=model)
    assert_allclose(res.standard_uncertainty, gum.combined_standard_uncertainty, rtol=0.01)
    bad = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.0], [0.5, 0.0, 1.0]])
    with pytest.raises(ValueError, match="must be normal"):
        mc.sample_inputs(model=MeasurementModel("y", "", inputs, lambda v: v["a"], correlation=bad),
                         seed=0, block=0, size=10)


def test_gum_validated_for_a_near_linear_coil_constant():
    # currents and fields with normal errors: eq. 20 is near linear at these levels
    inputs = (Input.normal("I1", 0.95, standard_uncertainty=4e-6),
              Input.normal("I2", -0.95, standard_uncertainty=4e-6),
              Input.normal("B1", 77_650.0, standard_uncertainty=1.2),
              Input.normal("B2", 52_020.0, standard_uncertainty=1.2),
              Input.normal("B_E", 49_160.0, standard_uncertainty=1.2))
    model = MeasurementModel("S", "nT/A", inputs, lambda v: np.sqrt(
        (v["I1"] * v["B2"] ** 2 - v["I2"] * v["B1"] ** 2 - (v["I1"] - v["I2"]) * v["B_E"] ** 2)
        / (v["I1"] * v["I2"] * (v["I2"] - v["I1"]))))
    gum = evaluate_budget(model=model)
    res = mc.run_adaptive(model=model, seed=8)
    check = mc.validate_gum(estimate=gum.estimate, standard_uncertainty=gum.combined_standard_uncertainty,
                            expanded_uncertainty=gum.expanded_uncertainty(), mc=res)
    assert check.validated, check
    assert_allclose(res.standard_uncertainty, gum.combined_standard_uncertainty, rtol=0.01)


def test_gum_not_validated_for_a_strongly_nonlinear_coil_constant():
    # weak excitation (S*I = 425 nT, a Niemegk-like coil at 50 mA) against 0.3 nT field
    # noise: S^2 is known to ~20 % and S = sqrt(S^2) is skewed; the linearisation is poor
    s_true, i, along, ambient = 8_500.0, 0.05, 20_000.0, 49_000.0
    perp = math.sqrt(ambient**2 - along**2)
    b1, b2 = math.hypot(i * s_true + along, perp), math.hypot(-i * s_true + along, perp)
    inputs = (Input.normal("B1", b1, standard_uncertainty=0.3),
              Input.normal("B2", b2, standard_uncertainty=0.3),
              Input.normal("B_E", ambient, standard_uncertainty=0.3))

    def f(v):
        s2 = (i * v["B2"] ** 2 + i * v["B1"] ** 2 - 2 * i * v["B_E"] ** 2) / (2 * i**3)
        return np.sqrt(s2) if np.iscomplexobj(s2) else np.sqrt(np.where(s2 > 0, s2, np.nan))

    model = MeasurementModel("S", "nT/A", inputs, f)
    gum = evaluate_budget(model=model)
    assert_allclose(gum.estimate, s_true, rtol=1e-6)
    res = mc.run(model=model, trials=400_000, seed=9)
    check = mc.validate_gum(estimate=gum.estimate, standard_uncertainty=gum.combined_standard_uncertainty,
                            expanded_uncertainty=gum.expanded_uncertainty(), mc=res)
    assert 0.05 < gum.combined_standard_uncertainty / s_true < 0.2
    assert not check.validated
    assert check.d_low > 10 * check.tolerance
    # sqrt is concave: the Monte Carlo interval sits below y +- U at both ends
    assert res.interval[0] < check.gum_interval[0] and res.interval[1] < check.gum_interval[1]
    assert res.mean < gum.estimate - 20
