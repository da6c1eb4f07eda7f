"""How results are rounded for reporting: one rule for the certificate and the UI.

GUM 7.2.6: the expanded uncertainty is stated with (at most) two significant digits
and the value is rounded to the same decimal place. The frontend's
`frontend/src/format/quantity.ts` implements the same rule; both round the full
precision value once, so the screen and the certificate show the same digits.
"""

import math


def decimals_for(uncertainty: float, significant: int = 2) -> int:
    """Decimal places that show `uncertainty` with `significant` significant digits."""
    if not math.isfinite(uncertainty) or uncertainty <= 0:
        return 2
    return max(0, significant - 1 - math.floor(math.log10(uncertainty)))


def reported(value: float, uncertainty: float, unit: str) -> tuple[str, str]:
    """("46498.07 nT/A", "0.094 nT/A"): value and uncertainty rounded at the uncertainty's place."""
    d = decimals_for(uncertainty)
    return f"{value:.{d}f} {unit}", f"{uncertainty:.{d}f} {unit}"
