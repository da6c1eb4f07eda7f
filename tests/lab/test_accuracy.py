"""The bound of one reading from an accuracy specification, against values worked by hand."""

import math

import pytest
from numpy.testing import assert_allclose

from gausslab.lab.accuracy import Absolute, PpmOfRange, describe, half_width, standard_uncertainty

SQRT3 = math.sqrt(3)
# Agilent 34401A, DC voltage, 10 V range, 1 year: ±(35 ppm of reading + 5 ppm of range)
DMM_10V = [{"kind": "ppm_of_reading", "ppm": 35},
           {"kind": "ppm_of_range", "ppm": 5, "range": 10, "unit": "V"}]


def test_ppm_of_reading_and_of_range_add_as_the_data_sheet_does():
    # 5 V on the 10 V range: 35e-6 · 5 V + 5e-6 · 10 V = 175 µV + 50 µV = 225 µV
    assert_allclose(half_width(DMM_10V, 5.0, unit="V"), 225e-6, rtol=1e-12)
    assert_allclose(standard_uncertainty(DMM_10V, 5.0, unit="V"), 225e-6 / SQRT3, rtol=1e-12)
    # the sign of the reading does not matter; at zero only the range term is left
    assert_allclose(half_width(DMM_10V, -5.0, unit="V"), 225e-6, rtol=1e-12)
    assert_allclose(half_width(DMM_10V, 0.0, unit="V"), 50e-6, rtol=1e-12)


def test_an_absolute_bound_does_not_depend_on_the_reading():
    gsm19 = [{"kind": "absolute", "value": 0.1, "unit": "nT"}]
    for reading in (20_000.0, 48_143.0):
        assert_allclose(half_width(gsm19, reading, unit="nT"), 0.1, rtol=1e-12)
        assert_allclose(standard_uncertainty(gsm19, reading, unit="nT"), 0.0577350269,
                        rtol=1e-9)


def test_terms_in_prefixed_units_are_converted_to_the_readings_unit():
    # ADCMT 6243 (typical): 200 ppm of setting + 5 µA, at 0.95 A: 190 µA + 5 µA = 195 µA
    source = [{"kind": "ppm_of_reading", "ppm": 200},
              {"kind": "absolute", "value": 5, "unit": "µA"}]
    assert_allclose(half_width(source, 0.95, unit="A"), 195e-6, rtol=1e-12)
    in_amperes = [source[0], {"kind": "absolute", "value": 5e-6, "unit": "A"}]
    assert_allclose(half_width(in_amperes, 950.0, unit="mA"), 0.195, rtol=1e-12)
    assert_allclose(half_width(in_amperes, 0.95, unit="A"), 195e-6, rtol=1e-12)
    # the 10 V range term (50 µV) for a reading in mV; Greek mu and micro sign alike
    assert_allclose(half_width(DMM_10V[1:], 5000.0, unit="mV"), 0.05, rtol=1e-12)
    assert_allclose(half_width([{"kind": "absolute", "value": 50, "unit": "μV"}], 1.0,
                               unit="µV"), 50, rtol=1e-12)


def test_a_normal_term_is_an_expanded_uncertainty():
    shunt = [{"kind": "absolute", "value": 2e-6, "unit": "Ω", "distribution": "normal",
              "coverage_factor": 2}]
    assert_allclose(standard_uncertainty(shunt, 1.000012, unit="Ω"), 1e-6, rtol=1e-12)
    assert_allclose(half_width(shunt, 1.000012, unit="Ω"), SQRT3 * 1e-6, rtol=1e-12)
    # mixed: 0.1 nT rectangular + 0.05 nT at k = 2: u = 0.1/√3 + 0.025 = 0.08273503 nT
    mixed = [{"kind": "absolute", "value": 0.1, "unit": "nT"},
             {"kind": "absolute", "value": 0.05, "unit": "nT", "distribution": "normal"}]
    assert_allclose(standard_uncertainty(mixed, 1.0, unit="nT"), 0.0827350269, rtol=1e-9)
    assert_allclose(half_width(mixed, 1.0, unit="nT"), 0.1 + SQRT3 * 0.025, rtol=1e-12)


def test_models_and_stored_dicts_give_the_same_bound():
    models = [PpmOfRange(kind="ppm_of_range", ppm=5, range=10, unit="V"),
              Absolute(kind="absolute", value=1e-6, unit="V")]
    dicts = [m.model_dump() for m in models]
    assert half_width(models, 3.0, unit="V") == half_width(dicts, 3.0, unit="V")
    assert_allclose(half_width(models, 3.0, unit="V"), 51e-6, rtol=1e-12)
    assert half_width([], 3.0, unit="V") == standard_uncertainty([], 3.0) == 0.0
    assert half_width(DMM_10V, 5.0) == half_width(DMM_10V, 5.0, unit="V")  # unit unchecked


@pytest.mark.parametrize(("terms", "reading", "unit", "message"), [
    ([{"kind": "absolute", "value": 0.1, "unit": "nT"}], 1.0, "A",
     "an accuracy term in 'nT' does not apply to a reading in 'A'"),
    (DMM_10V, math.nan, "V", "the reading must be finite"),
    (DMM_10V, math.inf, "V", "the reading must be finite"),
    ([{"kind": "ppm_of_reading", "ppm": -1}], 1.0, "V", "greater than or equal to 0"),
    ([{"kind": "ppm_of_range", "ppm": 5, "range": 0, "unit": "V"}], 1.0, "V",
     "greater than 0"),
    ([{"kind": "percent", "value": 1}], 1.0, "V", "does not match any of the expected tags"),
])
def test_bad_terms_or_readings_are_value_errors(terms, reading, unit, message):
    with pytest.raises(ValueError, match=message):
        half_width(terms, reading, unit=unit)


def test_describe_reads_as_the_data_sheet():
    assert describe(DMM_10V) == "±(35 ppm of reading + 5 ppm of 10 V range)"
    assert describe([{"kind": "absolute", "value": 0.1, "unit": "nT"}]) == "±0.1 nT"
    assert describe([{"kind": "absolute", "value": 2e-6, "unit": "Ω",
                      "distribution": "normal"}]) == "±2e-06 Ω (k=2)"
    assert describe([]) == "no accuracy specification"
