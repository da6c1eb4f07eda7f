"""An instrument's accuracy specification as data, and the bound of one reading from it.

A manufacturer states accuracy as a sum of terms, e.g. the Agilent 34401A on its 10 V
range for one year: ±(35 ppm of reading + 5 ppm of range). Each term is an
:data:`AccuracyTerm`:

- ``ppm_of_reading``: ``ppm`` · 10⁻⁶ · |reading|
- ``ppm_of_range``: ``ppm`` · 10⁻⁶ · ``range`` (in ``unit``)
- ``absolute``: ``value`` (in ``unit``)

A term is a ``rectangular`` bound (the usual reading of a data sheet: the half-width a,
u = a/√3) or a ``normal`` expanded uncertainty U with its ``coverage_factor`` k
(u = U/k). The bound of one reading is the sum of its terms, as the data sheet adds them;
:func:`standard_uncertainty` adds the terms' standard uncertainties (the terms of one
specification are not independent, so they are not added in quadrature) and
:func:`half_width` is the half-width of the rectangular distribution with that standard
uncertainty (for rectangular terms only: simply the sum of the bounds).

The budgets take an instrument's ``accuracy`` list (as stored: a list of dicts, or the
models) and a reading through these two functions; keep their signatures stable.
"""

import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

SQRT3 = math.sqrt(3.0)

#: SI prefixes a term's unit may carry relative to the reading's (µ, μ and u all micro)
_PREFIXES = {"p": 1e-12, "n": 1e-9, "µ": 1e-6, "μ": 1e-6, "u": 1e-6, "m": 1e-3, "k": 1e3,
             "M": 1e6, "G": 1e9}


class _Term(BaseModel):
    model_config = ConfigDict(extra="forbid")

    distribution: Literal["rectangular", "normal"] = Field(
        default="rectangular",
        description="rectangular: the term is a bound (half-width a, u = a/√3); normal: an "
        "expanded uncertainty U with coverage_factor k (u = U/k)",
    )
    coverage_factor: float = Field(
        default=2.0, gt=0, le=10, allow_inf_nan=False,
        description="k of a normal term (ignored for a rectangular one)",
    )
    note: str = Field(default="", max_length=300, examples=["1 year, 23 °C ± 5 °C"])

    def standard_uncertainty(self, bound: float) -> float:
        return bound / (SQRT3 if self.distribution == "rectangular" else self.coverage_factor)


class PpmOfReading(_Term):
    """A bound proportional to the reading."""

    kind: Literal["ppm_of_reading"]
    ppm: float = Field(ge=0, le=1_000_000, allow_inf_nan=False, examples=[35])

    def bound(self, reading: float, unit: str | None) -> float:
        return self.ppm * 1e-6 * abs(reading)


class PpmOfRange(_Term):
    """A bound proportional to the full scale of the range used."""

    kind: Literal["ppm_of_range"]
    ppm: float = Field(ge=0, le=1_000_000, allow_inf_nan=False, examples=[5])
    range: float = Field(gt=0, allow_inf_nan=False, description="full scale of the range, "
                         "in unit", examples=[10])
    unit: str = Field(min_length=1, max_length=20, examples=["V"])

    def bound(self, reading: float, unit: str | None) -> float:
        return self.ppm * 1e-6 * self.range * _scale(self.unit, unit)


class Absolute(_Term):
    """A fixed bound, e.g. a magnetometer's absolute accuracy or an offset."""

    kind: Literal["absolute"]
    value: float = Field(ge=0, allow_inf_nan=False, examples=[0.1])
    unit: str = Field(min_length=1, max_length=20, examples=["nT"])

    def bound(self, reading: float, unit: str | None) -> float:
        return self.value * _scale(self.unit, unit)


AccuracyTerm = Annotated[PpmOfReading | PpmOfRange | Absolute, Field(discriminator="kind")]
_TERMS = TypeAdapter(list[AccuracyTerm])


def _scale(term_unit: str, reading_unit: str | None) -> float:
    """The factor from ``term_unit`` to ``reading_unit`` (e.g. µA → A: 1e-6)."""
    if reading_unit is None or term_unit == reading_unit:
        return 1.0

    def readings(unit: str) -> list[tuple[float, str]]:
        ways = [(1.0, unit)]
        if len(unit) > 1 and unit[0] in _PREFIXES:
            ways.append((_PREFIXES[unit[0]], unit[1:]))
        return ways

    for factor, base in readings(term_unit):
        for reading_factor, reading_base in readings(reading_unit):
            if base == reading_base:
                return factor / reading_factor
    raise ValueError(f"an accuracy term in {term_unit!r} does not apply to a reading in "
                     f"{reading_unit!r}")


def _terms(terms: Sequence[Any]) -> list[PpmOfReading | PpmOfRange | Absolute]:
    return _TERMS.validate_python(list(terms))  # stored dicts or the models themselves


def standard_uncertainty(terms: Sequence[Any], reading: float, *,
                         unit: str | None = None) -> float:
    """The standard uncertainty of one reading from an accuracy specification.

    Parameters
    ----------
    terms : sequence of AccuracyTerm or dict
        The specification, e.g. ``Instrument.accuracy`` as stored (dicts) or the models.
    reading : float
        The reading, in ``unit`` (its magnitude scales ``ppm_of_reading`` terms).
    unit : str, optional
        The reading's unit. Terms in the same unit or in a prefixed one (``µA`` for ``A``,
        ``nT`` for ``µT``) are converted to it; a term in another unit is a ``ValueError``.
        None: every term is taken in the reading's unit, unchecked.

    Returns
    -------
    float
        u in ``unit``: the sum of the terms' standard uncertainties (rectangular bound
        a/√3, normal U/k). 0.0 for an empty specification.

    Raises
    ------
    ValueError
        A reading that is not finite, a term that is not a valid AccuracyTerm (pydantic's
        ``ValidationError`` is a ``ValueError``) or whose unit does not fit the reading's.
    """
    if not math.isfinite(reading):
        raise ValueError(f"the reading must be finite, got {reading}")
    return math.fsum(term.standard_uncertainty(term.bound(reading, unit))
                     for term in _terms(terms))


def half_width(terms: Sequence[Any], reading: float, *, unit: str | None = None) -> float:
    """The half-width a of the rectangular distribution of one reading: √3 ·
    :func:`standard_uncertainty` (with rectangular terms only, the sum of their bounds, as
    the data sheet states it). Parameters as :func:`standard_uncertainty`; in ``unit``."""
    return SQRT3 * standard_uncertainty(terms, reading, unit=unit)


def describe(terms: Sequence[Any]) -> str:
    """The specification as a data sheet writes it, e.g.
    ``±(35 ppm of reading + 5 ppm of 10 V range)``; a normal term adds ``(k=2)``."""
    parts = []
    for term in _terms(terms):
        if isinstance(term, PpmOfReading):
            text = f"{term.ppm:g} ppm of reading"
        elif isinstance(term, PpmOfRange):
            text = f"{term.ppm:g} ppm of {term.range:g} {term.unit} range"
        else:
            text = f"{term.value:g} {term.unit}"
        if term.distribution == "normal":
            text += f" (k={term.coverage_factor:g})"
        parts.append(text)
    if not parts:
        return "no accuracy specification"
    return f"±{parts[0]}" if len(parts) == 1 else f"±({' + '.join(parts)})"
