"""E_n against hand-computed values of the thesis's comparisons (Tables 14, 20 and 22)."""

import math

import pytest
from numpy.testing import assert_allclose

from gausslab.science.comparison import compare, expanded_at_k2


def test_ptb_axis_x_scalar_against_nmr():
    # Table 14: OVH 46498.16 nT/A, u = 1.07 nT/A (k=1); NMR 46499.14 nT/A, u = 1.4 (k=1)
    outcome = compare(value=46498.16, expanded_uncertainty=1.07, coverage_factor=1,
                      reference_value=46499.14, reference_expanded_uncertainty=1.4,
                      reference_coverage_factor=1)
    # by hand: −0.98 / √(2.14² + 2.8²) = −0.98 / 3.52414 = −0.27808
    assert_allclose(outcome.normalised_error, -0.98 / math.sqrt(2.14**2 + 2.8**2), rtol=1e-9)
    assert_allclose(outcome.normalised_error, -0.27808, atol=5e-6)
    assert_allclose(outcome.difference, -0.98, atol=1e-9)
    assert outcome.satisfactory and outcome.bands_overlap


def test_niemegk_axis_x_scalar_against_caesium():
    # Table 20: 8506.3 ± 0.89 (k=1); Table 22: 8508 ± 1.1 (type A, k=1)
    outcome = compare(value=8506.3, expanded_uncertainty=0.89, coverage_factor=1,
                      reference_value=8508.0, reference_expanded_uncertainty=1.1,
                      reference_coverage_factor=1)
    assert_allclose(outcome.normalised_error, -1.7 / math.sqrt(1.78**2 + 2.2**2), rtol=1e-9)
    assert_allclose(outcome.normalised_error, -0.60073, atol=5e-6)
    assert_allclose(outcome.relative_difference, -1.7 / 8508.0, rtol=1e-9)


def test_an_unsatisfactory_result():
    outcome = compare(value=10.0, expanded_uncertainty=0.2, coverage_factor=2,
                      reference_value=10.5, reference_expanded_uncertainty=0.2,
                      reference_coverage_factor=2)
    assert_allclose(outcome.normalised_error, -0.5 / math.sqrt(0.08), rtol=1e-9)
    assert not outcome.satisfactory and not outcome.bands_overlap


def test_coverage_factors_are_brought_to_k2():
    assert expanded_at_k2(expanded_uncertainty=1.0, coverage_factor=1.0) == 2.0
    assert expanded_at_k2(expanded_uncertainty=2.2, coverage_factor=2.2) == 2.0
    with pytest.raises(ValueError, match="coverage_factor"):
        expanded_at_k2(expanded_uncertainty=1.0, coverage_factor=0)
    with pytest.raises(ValueError, match="both uncertainties are zero"):
        compare(value=1, expanded_uncertainty=0, coverage_factor=2, reference_value=1,
                reference_expanded_uncertainty=0, reference_coverage_factor=2)
