"""The thesis's comparisons, seeded in the demo so that a new user sees real ones.

- PTB Braunschweig (Table 14): the scalar calibration with the Overhauser magnetometer
  against PTB's NMR calibration of the Braunbek coil system; combined uncertainties k = 1.
- GFZ Niemegk (Tables 20–23): the scalar calibration against the observatory's caesium
  scalar calibration of the constants (Table 22, type A only) and its theodolite angle X–Y
  (Table 23); k = 1.
"""

from sqlalchemy import select
from sqlalchemy.orm import Session

from gausslab.comparisons import service
from gausslab.comparisons.models import Comparison
from gausslab.comparisons.schemas import ComparisonCreate, EntryCreate

OVERHAUSER = "scalar calibration, Overhauser magnetometer (this method)"
US = "Gausslab (thesis)"


def _entries(measurements: list[tuple[str, float, float, float, float]], *, reference_lab: str,
             reference_method: str, note: str) -> list[EntryCreate]:
    """(measurand, ours, u ours, theirs, u theirs) at k = 1 → entries, theirs the reference."""
    out = []
    for measurand, ours, u_ours, theirs, u_theirs in measurements:
        out += [
            EntryCreate(measurand=measurand, laboratory=reference_lab, method=reference_method,
                        value=theirs, expanded_uncertainty=u_theirs, coverage_factor=1,
                        is_reference=True, note=note),
            EntryCreate(measurand=measurand, laboratory=US, method=OVERHAUSER, value=ours,
                        expanded_uncertainty=u_ours, coverage_factor=1, note=note),
        ]
    return out


THESIS_COMPARISONS = [
    ComparisonCreate(
        title="PTB Braunschweig: coil constants, scalar vs NMR (thesis Table 14)",
        quantity="coil constant", unit="nT/A",
        description="Braunbek coil system of PTB. Combined standard uncertainties (k = 1) as "
        "printed in thesis Table 14; the thesis's Fig. 22 shows the overlap.",
        entries=_entries([
            ("X (N-S)", 46498.16, 1.07, 46499.14, 1.4),
            ("Y (E-W)", 48143.03, 1.15, 48143.59, 1.5),
            ("Z (vertical)", 49848.24, 1.28, 49848.21, 1.5),
        ], reference_lab="PTB", reference_method="NMR in the compensated field",
            note="thesis Table 14"),
    ),
    ComparisonCreate(
        title="GFZ Niemegk: coil constants, scalar vs caesium (thesis Tables 20 and 22)",
        quantity="coil constant", unit="nT/A",
        description="Helmholtz coil system of the Niemegk observatory. Ours: combined "
        "uncertainty (k = 1), Table 20; Niemegk: type A only (k = 1), Table 22.",
        entries=_entries([
            ("X (N-S)", 8506.3, 0.89, 8508.0, 1.1),
            ("Y (E-W)", 8132.2, 0.81, 8132.0, 1.2),
            ("Z (vertical)", 5499.1, 1.27, 5498.0, 1.4),
        ], reference_lab="GFZ Niemegk", reference_method="scalar, caesium magnetometer",
            note="thesis Tables 20 and 22"),
    ),
    ComparisonCreate(
        title="GFZ Niemegk: orthogonality X-Y, scalar vs theodolite (thesis Tables 21 and 23)",
        quantity="angle between coil axes", unit="deg",
        description="Ours: combined uncertainty (k = 1), Table 21; Niemegk: theodolite and "
        "AC zero search, type A (k = 1), Table 23. Only X-Y was calibrated by Niemegk.",
        entries=_entries([("X-Y", 89.91, 0.04, 89.92, 0.05)], reference_lab="GFZ Niemegk",
                         reference_method="theodolite, AC zero of a fluxgate",
                         note="thesis Tables 21 and 23"),
    ),
]


def seed_thesis_comparisons(session: Session) -> None:
    """Idempotent: adds the comparisons that are missing."""
    for data in THESIS_COMPARISONS:
        if session.scalar(select(Comparison.id).where(Comparison.title == data.title)) is None:
            service.create_comparison(session, data, actor=None)
