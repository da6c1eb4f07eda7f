"""A minimal calibration certificate as PDF (reportlab)."""

from dataclasses import dataclass
from datetime import datetime
from io import BytesIO

from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import getSampleStyleSheet
from reportlab.lib.units import mm
from reportlab.platypus import Paragraph, SimpleDocTemplate, Spacer, Table, TableStyle

from gausslab.certificates.rounding import decimals_for, reported


@dataclass(frozen=True)
class CertificateContent:
    number: str
    lab_name: str
    issued_at: datetime
    issued_by: str
    item: str  # the calibrated item, e.g. "Coil system 'PTB Braunbek', axis X (N-S)"
    procedure: str
    measured_from: datetime
    measured_to: datetime
    quantity: str
    value: float
    unit: str
    standard_uncertainty: float
    coverage_factor: float
    expanded_uncertainty: float
    uncertainty_statement: str
    rows: list[tuple[str, str]]  # further label/value lines (n, s, exclusions, ...)
    software_version: str


def _utc(t: datetime) -> str:
    return t.strftime("%Y-%m-%d %H:%M:%S UTC")


def render_certificate(c: CertificateContent) -> bytes:
    styles = getSampleStyleSheet()
    buffer = BytesIO()
    doc = SimpleDocTemplate(
        buffer, pagesize=A4, title=f"Calibration certificate {c.number}", author=c.lab_name,
        leftMargin=20 * mm, rightMargin=20 * mm, topMargin=20 * mm, bottomMargin=20 * mm,
        invariant=True,  # the same content gives the same bytes, so the hash is reproducible
    )
    table = Table(
        [
            ["Certificate number", c.number],
            ["Issued", _utc(c.issued_at)],
            ["Issued by", c.issued_by],
            ["Calibrated item", c.item],
            ["Procedure", c.procedure],
            ["Measured", f"{_utc(c.measured_from)} to {_utc(c.measured_to)}"],
            *c.rows,
            ["Software", f"Gausslab {c.software_version}"],
        ],
        colWidths=[50 * mm, 120 * mm],
    )
    table.setStyle(TableStyle([
        ("GRID", (0, 0), (-1, -1), 0.25, colors.grey),
        ("VALIGN", (0, 0), (-1, -1), "TOP"),
    ]))
    value, expanded = reported(c.value, c.expanded_uncertainty, c.unit)
    result = f"{c.quantity}: <b>{value}</b> &plusmn; {expanded} (k = {c.coverage_factor:g})"
    u_decimals = decimals_for(c.standard_uncertainty)
    doc.build([
        Paragraph(c.lab_name, styles["Title"]),
        Paragraph(f"Calibration certificate {c.number}", styles["Heading1"]),
        table,
        Spacer(1, 8 * mm),
        Paragraph("Result", styles["Heading2"]),
        Paragraph(result, styles["BodyText"]),
        Paragraph(
            f"Standard uncertainty u = {c.standard_uncertainty:.{u_decimals}f} {c.unit}. "
            f"{c.uncertainty_statement}",
            styles["BodyText"],
        ),
    ])
    return buffer.getvalue()
