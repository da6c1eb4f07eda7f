"""Comparing a laboratory's result with a reference (ISO/IEC 17043 B.3.1.3).

E_n = (x − x_ref) / √(U² + U_ref²) with both expanded uncertainties at k = 2 (≈ 95 %);
|E_n| ≤ 1 is satisfactory. Results reported with another coverage factor are brought to
k = 2 through their standard uncertainty, U₂ = 2·U/k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

EN_COVERAGE_FACTOR = 2.0


def expanded_at_k2(*, expanded_uncertainty: float, coverage_factor: float) -> float:
    """U at k = 2 from U reported at ``coverage_factor``."""
    if not (coverage_factor > 0 and math.isfinite(coverage_factor)):
        raise ValueError(f"coverage_factor must be finite and > 0, got {coverage_factor}")
    if not (expanded_uncertainty >= 0 and math.isfinite(expanded_uncertainty)):
        raise ValueError(f"expanded_uncertainty must be finite and >= 0, got "
                         f"{expanded_uncertainty}")
    return EN_COVERAGE_FACTOR * expanded_uncertainty / coverage_factor


@dataclass(frozen=True)
class ComparisonOutcome:
    difference: float  # x − x_ref, in the measurand's unit
    relative_difference: float  # (x − x_ref)/|x_ref|
    normalised_error: float  # E_n
    satisfactory: bool  # |E_n| ≤ 1
    bands_overlap: bool  # [x ± U₂] and [x_ref ± U_ref,2] intersect


def compare(*, value: float, expanded_uncertainty: float, coverage_factor: float,
            reference_value: float, reference_expanded_uncertainty: float,
            reference_coverage_factor: float) -> ComparisonOutcome:
    """E_n of a result against the reference, with both uncertainties brought to k = 2."""
    u_lab = expanded_at_k2(expanded_uncertainty=expanded_uncertainty,
                           coverage_factor=coverage_factor)
    u_ref = expanded_at_k2(expanded_uncertainty=reference_expanded_uncertainty,
                           coverage_factor=reference_coverage_factor)
    combined = math.hypot(u_lab, u_ref)
    if combined == 0:
        raise ValueError("both uncertainties are zero: E_n is undefined")
    difference = value - reference_value
    e_n = difference / combined
    return ComparisonOutcome(
        difference=difference,
        relative_difference=difference / abs(reference_value) if reference_value else math.nan,
        normalised_error=e_n,
        satisfactory=abs(e_n) <= 1.0,
        bands_overlap=abs(difference) <= u_lab + u_ref,
    )
