"""The reporting rule shared with the frontend (quantity.test.ts holds the same cases)."""

import pytest

from gausslab.certificates.rounding import decimals_for, reported


@pytest.mark.parametrize(
    ("uncertainty", "decimals"),
    [(0.2408, 2), (0.0943, 3), (0.1262, 2), (12.0, 0), (1234.0, 0), (0.0, 2), (float("nan"), 2)],
)
def test_two_significant_digits_of_the_uncertainty(uncertainty, decimals):
    assert decimals_for(uncertainty) == decimals


def test_value_is_rounded_at_the_place_of_its_uncertainty():
    assert reported(46498.0649, 0.0943, "nT/A") == ("46498.065 nT/A", "0.094 nT/A")
    assert reported(46498.0649, 0.1262, "nT/A") == ("46498.06 nT/A", "0.13 nT/A")
    assert reported(46498.1634, 0.2408, "nT/A") == ("46498.16 nT/A", "0.24 nT/A")
