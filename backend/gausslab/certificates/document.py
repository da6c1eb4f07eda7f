"""What a calibration certificate says, independent of how it is rendered.

One :class:`CertificateDocument` is rendered three ways — PDF for people, DCC XML for
machines (PTB schema), JSON for the API — so the three cannot disagree. The fields follow
ISO/IEC 17025 §7.8.2: title, laboratory, unique identification, customer, item, method,
dates of calibration and of issue, results with units and expanded uncertainty, conditions,
traceability, the person authorising, and the statement that the results relate only to the
item calibrated.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from datetime import datetime
from typing import Any

from gausslab.certificates.rounding import decimals_for, reported

RESULTS_RELATE_ONLY = "The results relate only to the item calibrated."
NO_INTERVAL = ("No recommendation on the calibration interval is given; the user decides when "
               "the item is to be recalibrated.")
COVERAGE_PROBABILITY = 0.95


@dataclass(frozen=True)
class Party:
    """A laboratory or customer: name and postal address lines."""

    name: str
    address: tuple[str, ...] = ()
    country_code: str | None = None  # ISO 3166-1 alpha-2
    email: str | None = None


@dataclass(frozen=True)
class ReportedResult:
    """One measured quantity with its expanded uncertainty (k, p ≈ 95 %)."""

    name: str
    value: float
    unit: str  # as printed, e.g. "nT/A"
    si_unit: str  # D-SI, e.g. r"\nano\tesla\per\ampere"
    standard_uncertainty: float
    coverage_factor: float
    expanded_uncertainty: float
    coverage_probability: float = COVERAGE_PROBABILITY

    def printed(self) -> tuple[str, str]:
        """("46498.07 nT/A", "0.094 nT/A"): value and U at U's second significant digit
        (GUM 7.2.6), as every rendering states them."""
        return reported(self.value, self.expanded_uncertainty, self.unit)

    def digits(self) -> tuple[str, str]:
        """The printed value and U without the unit (for the DCC's decimals)."""
        d = decimals_for(self.expanded_uncertainty)
        return f"{self.value:.{d}f}", f"{self.expanded_uncertainty:.{d}f}"


@dataclass(frozen=True)
class Standard:
    """A reference standard used, with the certificate that makes it traceable."""

    name: str  # e.g. "GEM Systems GSM-19 SIM-19001"
    kind: str
    certificate: str | None  # "PTB 12345 (calibrated 2026-03-01, due 2027-03-01)"


@dataclass(frozen=True)
class Condition:
    """An ambient or environmental condition during the calibration."""

    name: str
    text: str  # as printed, e.g. "48 732 nT, 5-minute peak-to-peak 2.1 nT"


@dataclass(frozen=True)
class RepetitionFigure:
    """Per-repetition values over time with their mean and its ±U band (thesis Figs 20,
    21, 24–26), drawn into the PDF."""

    caption: str
    y_label: str
    time_s: tuple[float, ...]  # of each repetition, from the start of the record
    values: tuple[float, ...]
    mean: float
    expanded_uncertainty: float


@dataclass(frozen=True)
class CertificateDocument:
    number: str
    laboratory: Party
    customer: Party
    item: str  # the calibrated item as named on the certificate
    item_identification: str  # serial or inventory number
    item_manufacturer: str | None
    method: str
    method_reference: str
    performed_from: datetime
    performed_to: datetime
    issued_at: datetime
    authorised_by: str  # the signer
    authorised_role: str
    results: tuple[ReportedResult, ...]
    uncertainty_statement: str
    conditions: tuple[Condition, ...]
    standards: tuple[Standard, ...]
    details: tuple[tuple[str, str], ...] = ()  # further label/value lines (n, s, exclusions)
    figures: tuple[RepetitionFigure, ...] = ()
    replaces: str | None = None  # the number of the certificate this one amends
    amendment_reason: str | None = None
    software_version: str = ""
    title: str = "Calibration certificate"
    statements: tuple[str, ...] = field(default=(RESULTS_RELATE_ONLY, NO_INTERVAL))

    @property
    def traceability_statement(self) -> str:
        names = "; ".join(f"{s.name}" + (f", certificate {s.certificate}" if s.certificate
                                         else "") for s in self.standards)
        return ("The measurements are traceable to national standards through the reference "
                f"standards used: {names}." if names else
                "No reference standard is recorded for this calibration.")

    def as_json(self) -> dict[str, Any]:
        """The JSON rendering (figures left out: they are in the PDF)."""
        out = asdict(self)
        out.pop("figures")
        for key in ("performed_from", "performed_to", "issued_at"):
            out[key] = getattr(self, key).isoformat()
        out["traceability_statement"] = self.traceability_statement
        for result, printed in zip(out["results"], self.results, strict=True):
            result["printed_value"], result["printed_expanded_uncertainty"] = printed.printed()
        return out
