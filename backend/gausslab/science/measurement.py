"""Inputs, instruments and measurement models shared by the GUM and Monte Carlo code.

A :class:`MeasurementModel` is the one description of a measurement that both
:mod:`gausslab.science.gum` (law of propagation, JCGM 100) and
:mod:`gausslab.science.montecarlo` (JCGM 101) evaluate, so the two can never
disagree about which inputs exist or how they are distributed.

Inputs are modelled at the measurement chain (SCIENCE §1, §6): a voltmeter
reading and a shunt rather than a current, a magnetometer reading plus a shared
offset rather than a field. An error source shared by several readings is then
*one* input, and the correlation it causes comes out of the model instead of
being guessed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Distribution = Literal["normal", "rectangular", "triangular", "arcsine", "t"]
UncertaintyType = Literal["A", "B"]

# Standard deviation of each distribution per unit of its scale parameter.
_STD_PER_SCALE = {
    "normal": 1.0,
    "rectangular": 1.0 / math.sqrt(3.0),
    "triangular": 1.0 / math.sqrt(6.0),
    "arcsine": 1.0 / math.sqrt(2.0),
    "t": 1.0,  # GUM convention: u = s/sqrt(n) with nu = n - 1 (see Input.type_a)
}


@dataclass(frozen=True)
class Input:
    """One input quantity of a measurement model with its probability distribution.

    Use the constructors (:meth:`normal`, :meth:`rectangular`, :meth:`triangular`,
    :meth:`arcsine`, :meth:`type_a`) rather than the raw fields.

    Attributes
    ----------
    name : str
        Key under which the model function receives the value.
    estimate : float
        Best estimate (expectation), in ``unit``.
    distribution : {"normal", "rectangular", "triangular", "arcsine", "t"}
    scale : float
        ``normal``: the standard uncertainty; ``rectangular``/``triangular``/
        ``arcsine``: the half-width a; ``t``: the scale s/sqrt(n).
    degrees_of_freedom : float
        ``inf`` for type B inputs known exactly enough.
    uncertainty_type : {"A", "B"}
    coverage_factor : float or None
        The k stated on a certificate (for the budget table only).
    unit, description : str
        For budget tables.
    """

    name: str
    estimate: float
    distribution: Distribution
    scale: float
    degrees_of_freedom: float = math.inf
    uncertainty_type: UncertaintyType = "B"
    coverage_factor: float | None = None
    unit: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if self.distribution not in _STD_PER_SCALE:
            raise ValueError(f"unknown distribution {self.distribution!r} for input {self.name!r}")
        if not (math.isfinite(self.estimate) and math.isfinite(self.scale)):
            raise ValueError(f"input {self.name!r}: estimate and uncertainty must be finite")
        if self.scale < 0:
            raise ValueError(f"input {self.name!r}: uncertainty must be >= 0, got {self.scale}")
        if not self.degrees_of_freedom > 0:
            raise ValueError(f"input {self.name!r}: degrees of freedom must be > 0")
        if self.distribution == "t" and not math.isfinite(self.degrees_of_freedom):
            raise ValueError(f"input {self.name!r}: a t-distribution needs finite degrees of freedom")

    # -- constructors ---------------------------------------------------------------
    @classmethod
    def normal(
        cls,
        name: str,
        estimate: float,
        *,
        standard_uncertainty: float | None = None,
        expanded_uncertainty: float | None = None,
        k: float = 2.0,
        degrees_of_freedom: float = math.inf,
        unit: str = "",
        description: str = "",
    ) -> Input:
        """Gaussian input, from u or from a certificate's U with coverage factor k."""
        if (standard_uncertainty is None) == (expanded_uncertainty is None):
            raise ValueError(f"input {name!r}: give exactly one of standard_uncertainty, expanded_uncertainty")
        if standard_uncertainty is None:
            if not k > 0:
                raise ValueError(f"input {name!r}: coverage factor k must be > 0, got {k}")
            return cls(name, float(estimate), "normal", float(expanded_uncertainty) / k,
                       degrees_of_freedom, "B", k, unit, description)
        return cls(name, float(estimate), "normal", float(standard_uncertainty),
                   degrees_of_freedom, "B", None, unit, description)

    @classmethod
    def rectangular(cls, name: str, estimate: float, *, half_width: float,
                    unit: str = "", description: str = "") -> Input:
        """Uniform on [estimate - a, estimate + a]; u = a/sqrt(3)."""
        return cls(name, float(estimate), "rectangular", float(half_width), unit=unit,
                   description=description)

    @classmethod
    def triangular(cls, name: str, estimate: float, *, half_width: float,
                   unit: str = "", description: str = "") -> Input:
        """Symmetric triangular on [estimate - a, estimate + a]; u = a/sqrt(6)."""
        return cls(name, float(estimate), "triangular", float(half_width), unit=unit,
                   description=description)

    @classmethod
    def arcsine(cls, name: str, estimate: float, *, half_width: float,
                unit: str = "", description: str = "") -> Input:
        """U-shaped (e.g. a sinusoid of amplitude a); u = a/sqrt(2)."""
        return cls(name, float(estimate), "arcsine", float(half_width), unit=unit,
                   description=description)

    @classmethod
    def type_a(cls, name: str, mean: float, *, standard_error: float, degrees_of_freedom: float,
               unit: str = "", description: str = "") -> Input:
        """Type A input from n repeated observations: mean, s/sqrt(n), nu = n - 1.

        GUM uses u = s/sqrt(n) with nu degrees of freedom.  Monte Carlo samples the
        scaled and shifted t-distribution of JCGM 101 §6.4.9, whose standard deviation
        is larger, s/sqrt(n)*sqrt(nu/(nu - 2)); that difference is intended.
        """
        return cls(name, float(mean), "t", float(standard_error), float(degrees_of_freedom), "A",
                   unit=unit, description=description)

    # -- properties -----------------------------------------------------------------
    @property
    def standard_uncertainty(self) -> float:
        """Standard uncertainty u(x) in ``unit`` (GUM convention)."""
        return self.scale * _STD_PER_SCALE[self.distribution]

    def sample(self, *, rng: np.random.Generator, size: int) -> np.ndarray:
        """Draw ``size`` values from the input's distribution, shape (size,)."""
        loc, a = self.estimate, self.scale
        match self.distribution:
            case "normal":
                return rng.normal(loc, a, size)
            case "rectangular":
                return rng.uniform(loc - a, loc + a, size)
            case "triangular":
                # sum of two uniforms on (-a/2, a/2) is triangular on (-a, a)
                return loc + a * (rng.random(size) + rng.random(size) - 1.0)
            case "arcsine":
                return loc + a * np.sin(2.0 * np.pi * rng.random(size))  # JCGM 101 §6.4.6
            case "t":
                return loc + a * rng.standard_t(self.degrees_of_freedom, size)
        raise AssertionError(self.distribution)  # unreachable: checked in __post_init__


@dataclass(frozen=True)
class MeasurementModel:
    """A scalar measurement model y = f(x) with declared inputs.

    Attributes
    ----------
    output : str
        Name of the measurand, e.g. ``"S_X"``.
    output_unit : str
    inputs : tuple of Input
    function : callable
        ``function(values) -> y`` where ``values`` maps each input name to an array
        (all of one shape, real or complex) and ``y`` has that shape.  It must be
        vectorised and, for complex-step sensitivities, analytic (no ``abs``, ``np.real``).
        A trial whose evaluation fails (e.g. a non-converged solve) returns NaN.
    correlation : ndarray or None
        Correlation matrix of the inputs, shape (n, n), in ``inputs`` order; ``None``
        means independent (preferred: model shared error sources as inputs instead).
    """

    output: str
    output_unit: str
    inputs: tuple[Input, ...]
    function: Callable[[Mapping[str, np.ndarray]], np.ndarray]
    correlation: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        names = [x.name for x in self.inputs]
        if len(set(names)) != len(names):
            raise ValueError(f"input names must be unique, got {names}")
        if not names:
            raise ValueError("a measurement model needs at least one input")
        if self.correlation is not None:
            r = np.asarray(self.correlation, dtype=float)
            n = len(names)
            if r.shape != (n, n):
                raise ValueError(f"correlation must have shape ({n}, {n}), got {r.shape}")
            if not np.allclose(r, r.T) or not np.allclose(np.diag(r), 1.0) or np.any(np.abs(r) > 1):
                raise ValueError("correlation must be symmetric with unit diagonal and |r| <= 1")
            if np.linalg.eigvalsh(r).min() < -1e-12:
                raise ValueError("correlation matrix is not positive semi-definite")
            object.__setattr__(self, "correlation", r)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(x.name for x in self.inputs)

    @property
    def estimates(self) -> dict[str, float]:
        return {x.name: x.estimate for x in self.inputs}

    def evaluate(self, values: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Evaluate the model at ``values`` (default: at the input estimates)."""
        if values is None:
            values = {k: np.asarray(v) for k, v in self.estimates.items()}
        return self.function(values)


# -- instruments of the measurement chain ------------------------------------------------
@dataclass(frozen=True)
class Voltmeter:
    """DC voltmeter accuracy: +-(gain_ppm * |reading| + range_ppm * range_v), a rectangular bound.

    Defaults are the Agilent/Keysight 3458A 1 V range as used at PTB (thesis 3.5).
    """

    range_v: float = 1.0
    gain_ppm: float = 8.0
    range_ppm: float = 0.3

    def half_width_v(self, reading_v: float) -> float:
        """Half-width of the rectangular error bound of one reading, in V."""
        return 1e-6 * (self.gain_ppm * abs(reading_v) + self.range_ppm * self.range_v)


@dataclass(frozen=True)
class Shunt:
    """Shunt resistor from its certificate: R, expanded uncertainty U, coverage factor k."""

    resistance_ohm: float
    expanded_uncertainty_ohm: float
    coverage_factor: float = 2.0

    def __post_init__(self) -> None:
        if not self.resistance_ohm > 0:
            raise ValueError(f"shunt resistance must be > 0 ohm, got {self.resistance_ohm}")


@dataclass(frozen=True)
class Magnetometer:
    """Scalar magnetometer in the coil centre.

    Attributes
    ----------
    accuracy_nt : float
        Half-width of the absolute error, modelled as one rectangular offset shared by
        every reading of a sequence (GSM-19: 0.1 nT).
    ambient_stability_nt : float
        Half-width of the ambient variation within one step, one rectangular input per
        reading (thesis: Pruhonice 5 nT, PTB 2 nT, Niemegk 0.1 nT).
    """

    accuracy_nt: float
    ambient_stability_nt: float
