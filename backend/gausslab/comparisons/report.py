"""The comparison report (PDF): the table of E_n and an overlap chart per measurand in the
style of thesis Figs 22, 30 and 31 — each laboratory's value with its k = 2 band, drawn
relative to the reference value."""

from datetime import datetime
from io import BytesIO

from reportlab.graphics.shapes import Drawing, Line, Rect, String
from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import getSampleStyleSheet
from reportlab.lib.units import mm
from reportlab.platypus import Paragraph, SimpleDocTemplate, Spacer, Table, TableStyle

from gausslab.comparisons.schemas import ComparisonDetail, MeasurandComparison

CHART_WIDTH, CHART_HEIGHT = 170 * mm, 55 * mm
BAND = colors.Color(0.2, 0.4, 0.8, alpha=0.25)
REFERENCE_BAND = colors.Color(0.85, 0.5, 0.1, alpha=0.25)


def _g(x: float) -> str:
    return f"{x:.6g}"


def overlap_chart(measurand: MeasurandComparison, unit: str) -> Drawing:
    """Each entry as a point with its ±U (k = 2) bar, the reference's band shaded."""
    reference = measurand.reference
    entries = [(reference, measurand.reference_expanded_uncertainty_k2)] if reference else []
    entries += [(o.entry, o.expanded_uncertainty_k2) for o in measurand.outcomes]
    origin = reference.value if reference else entries[0][0].value
    lows = [e.value - u - origin for e, u in entries]
    highs = [e.value + u - origin for e, u in entries]
    span = max(max(highs) - min(lows), 1e-12)
    low, high = min(lows) - 0.1 * span, max(highs) + 0.1 * span
    left, bottom, plot_w, plot_h = 30 * mm, 8 * mm, CHART_WIDTH - 35 * mm, CHART_HEIGHT - 14 * mm

    def y(v: float) -> float:
        return bottom + (v - low) / (high - low) * plot_h

    drawing = Drawing(CHART_WIDTH, CHART_HEIGHT)
    drawing.add(String(0, CHART_HEIGHT - 4 * mm, f"{measurand.measurand}: value − reference "
                       f"({unit}), bars ±U (k = 2)", fontSize=8))
    drawing.add(Line(left, bottom, left, bottom + plot_h, strokeWidth=0.5))
    for v in (low, 0.0, high):
        drawing.add(Line(left - 2, y(v), left, y(v), strokeWidth=0.5))
        drawing.add(String(2, y(v) - 3, _g(v), fontSize=7))
    if reference:
        u_ref = measurand.reference_expanded_uncertainty_k2 or 0.0
        drawing.add(Rect(left, y(-u_ref), plot_w, y(u_ref) - y(-u_ref), fillColor=REFERENCE_BAND,
                         strokeColor=None))
    drawing.add(Line(left, y(0), left + plot_w, y(0), strokeWidth=0.3,
                     strokeDashArray=[2, 2]))
    step = plot_w / (len(entries) + 1)
    for index, (entry, u) in enumerate(entries, start=1):
        x, v = left + index * step, entry.value - origin
        drawing.add(Rect(x - 4, y(v - u), 8, y(v + u) - y(v - u), fillColor=BAND,
                         strokeColor=colors.black, strokeWidth=0.4))
        drawing.add(Line(x - 6, y(v), x + 6, y(v), strokeWidth=1.2))
        drawing.add(String(x, 1 * mm, entry.laboratory[:30], fontSize=6.5,
                           textAnchor="middle"))
    return drawing


def render_report(comparison: ComparisonDetail, *, lab_name: str, generated_at: datetime
                  ) -> bytes:
    styles = getSampleStyleSheet()
    buffer = BytesIO()
    doc = SimpleDocTemplate(buffer, pagesize=A4, title=f"Comparison: {comparison.title}",
                            author=lab_name, leftMargin=20 * mm, rightMargin=20 * mm,
                            topMargin=20 * mm, bottomMargin=20 * mm, invariant=True)
    story = [
        Paragraph(f"Inter-laboratory comparison: {comparison.title}", styles["Title"]),
        Paragraph(f"{lab_name} — {comparison.quantity} in {comparison.unit}; generated "
                  f"{generated_at:%Y-%m-%d %H:%M} UTC", styles["Normal"]),
        Spacer(1, 4 * mm),
    ]
    if comparison.description:
        story += [Paragraph(comparison.description, styles["Normal"]), Spacer(1, 4 * mm)]
    story.append(Paragraph(
        "E<sub>n</sub> = (x − x<sub>ref</sub>)/√(U² + U<sub>ref</sub>²) with both expanded "
        "uncertainties at k = 2 (a result reported at another k is brought to k = 2 through "
        "its standard uncertainty); |E<sub>n</sub>| ≤ 1 is satisfactory.", styles["Normal"]))
    for measurand in comparison.measurands:
        story += [Spacer(1, 5 * mm), Paragraph(measurand.measurand, styles["Heading2"])]
        rows = [["Laboratory", "Method", "Value", "U (k = 2)", "x − x_ref", "E_n", ""]]
        if measurand.reference:
            r = measurand.reference
            rows.append([r.laboratory, r.method, _g(r.value),
                         _g(measurand.reference_expanded_uncertainty_k2 or 0), "—", "—",
                         "reference"])
        for o in measurand.outcomes:
            rows.append([o.entry.laboratory, o.entry.method, _g(o.entry.value),
                         _g(o.expanded_uncertainty_k2), _g(o.difference),
                         f"{o.normalised_error:.2f}",
                         "satisfactory" if o.satisfactory else "NOT satisfactory"])
        if not measurand.reference:
            rows.append(["(no reference entry: E_n cannot be computed)", "", "", "", "", "", ""])
        table = Table(rows, repeatRows=1)
        table.setStyle(TableStyle([
            ("FONTSIZE", (0, 0), (-1, -1), 8),
            ("FONTNAME", (0, 0), (-1, 0), "Helvetica-Bold"),
            ("LINEBELOW", (0, 0), (-1, 0), 0.5, colors.black),
        ]))
        story.append(table)
        if measurand.reference or measurand.outcomes:
            story += [Spacer(1, 3 * mm), overlap_chart(measurand, comparison.unit)]
    doc.build(story, onFirstPage=_footer, onLaterPages=_footer)
    return buffer.getvalue()


def _footer(canvas, doc) -> None:
    canvas.saveState()
    canvas.setFont("Helvetica", 7)
    canvas.drawRightString(A4[0] - 20 * mm, 10 * mm, f"page {doc.page}")
    canvas.restoreState()
