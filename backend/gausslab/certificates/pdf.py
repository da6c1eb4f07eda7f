"""The certificate as PDF (reportlab): ISO/IEC 17025 §7.8 content, the certificate's number
and "page x of y" on every page, the per-repetition figure drawn in.

``invariant=True`` makes the bytes a function of the content alone, so re-rendering the
same document reproduces its hash.
"""

from __future__ import annotations

from io import BytesIO
from xml.sax.saxutils import escape

from reportlab.graphics.shapes import Drawing, Line, PolyLine, Rect, String
from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import getSampleStyleSheet
from reportlab.lib.units import mm
from reportlab.pdfgen.canvas import Canvas
from reportlab.platypus import KeepTogether, Paragraph, SimpleDocTemplate, Spacer, Table, TableStyle

from gausslab.certificates.document import CertificateDocument, RepetitionFigure
from gausslab.certificates.rounding import decimals_for

MARGIN = 20 * mm
BAND = colors.Color(0.2, 0.4, 0.8, alpha=0.2)


def _utc(t) -> str:
    return t.strftime("%Y-%m-%d %H:%M UTC")


def _p(text: str, style) -> Paragraph:
    return Paragraph(escape(text), style)


def _table(rows: list[list], widths: list[float]) -> Table:
    table = Table(rows, colWidths=widths)
    table.setStyle(TableStyle([
        ("GRID", (0, 0), (-1, -1), 0.25, colors.grey),
        ("VALIGN", (0, 0), (-1, -1), "TOP"),
        ("FONTSIZE", (0, 0), (-1, -1), 8.5),
    ]))
    return table


def repetition_drawing(figure: RepetitionFigure, width: float = 170 * mm,
                       height: float = 60 * mm) -> Drawing:
    """The values against time with the mean line and the ±U band."""
    left, bottom = 22 * mm, 10 * mm
    plot_w, plot_h = width - left - 4 * mm, height - bottom - 8 * mm
    lows = [*figure.values, figure.mean - figure.expanded_uncertainty]
    highs = [*figure.values, figure.mean + figure.expanded_uncertainty]
    low, high = min(lows), max(highs)
    pad = 0.08 * ((high - low) or abs(figure.mean) * 1e-6 or 1.0)
    low, high = low - pad, high + pad
    t0, t1 = min(figure.time_s), max(figure.time_s)
    span_t = (t1 - t0) or 1.0

    def x(t: float) -> float:
        return left + (t - t0) / span_t * plot_w

    def y(v: float) -> float:
        return bottom + (v - low) / (high - low) * plot_h

    d = decimals_for((high - low) / 10, significant=2)
    drawing = Drawing(width, height)
    drawing.add(String(left, height - 5 * mm, figure.caption, fontSize=8))
    drawing.add(Rect(left, y(figure.mean - figure.expanded_uncertainty), plot_w,
                     y(figure.mean + figure.expanded_uncertainty)
                     - y(figure.mean - figure.expanded_uncertainty),
                     fillColor=BAND, strokeColor=None))
    drawing.add(Line(left, y(figure.mean), left + plot_w, y(figure.mean), strokeWidth=0.6,
                     strokeColor=colors.Color(0.2, 0.4, 0.8)))
    drawing.add(Line(left, bottom, left, bottom + plot_h, strokeWidth=0.5))
    drawing.add(Line(left, bottom, left + plot_w, bottom, strokeWidth=0.5))
    for v in (low + pad, figure.mean, high - pad):
        drawing.add(String(left - 2, y(v) - 2.5, f"{v:.{d}f}", fontSize=6.5, textAnchor="end"))
    drawing.add(String(left + plot_w / 2, 1 * mm, "time from the start of the record (s); "
                       f"{figure.y_label}", fontSize=6.5, textAnchor="middle"))
    drawing.add(String(left, bottom - 4 * mm, f"{t0:.0f}", fontSize=6.5))
    drawing.add(String(left + plot_w, bottom - 4 * mm, f"{t1:.0f}", fontSize=6.5,
                       textAnchor="end"))
    points = [c for t, v in zip(figure.time_s, figure.values, strict=True) for c in (x(t), y(v))]
    if len(points) >= 4:
        drawing.add(PolyLine(points, strokeWidth=0.4, strokeColor=colors.grey))
    for t, v in zip(figure.time_s, figure.values, strict=True):
        drawing.add(Rect(x(t) - 1.2, y(v) - 1.2, 2.4, 2.4, fillColor=colors.black,
                         strokeColor=None))
    return drawing


def render_pdf(doc: CertificateDocument) -> bytes:
    styles = getSampleStyleSheet()
    body, heading = styles["BodyText"], styles["Heading2"]
    buffer = BytesIO()
    pdf = SimpleDocTemplate(
        buffer, pagesize=A4, title=f"{doc.title} {doc.number}", author=doc.laboratory.name,
        leftMargin=MARGIN, rightMargin=MARGIN, topMargin=MARGIN, bottomMargin=MARGIN + 4 * mm,
        invariant=True,
    )
    wide = [50 * mm, 120 * mm]
    story = [
        _p(doc.laboratory.name, styles["Title"]),
        _p("; ".join(doc.laboratory.address), styles["Normal"]) if doc.laboratory.address
        else Spacer(1, 0),
        _p(f"{doc.title} {doc.number}", styles["Heading1"]),
    ]
    if doc.replaces:
        story.append(_p(f"This certificate amends and replaces certificate {doc.replaces}"
                        + (f": {doc.amendment_reason}" if doc.amendment_reason else "."), body))
    story.append(_table([
        ["Certificate number", doc.number],
        ["Customer", _p("; ".join((doc.customer.name, *doc.customer.address)), body)],
        ["Calibrated item", _p(doc.item, body)],
        ["Identification", doc.item_identification],
        ["Manufacturer", doc.item_manufacturer or "—"],
        ["Method", _p(f"{doc.method} ({doc.method_reference})", body)],
        ["Date of calibration", f"{_utc(doc.performed_from)} to {_utc(doc.performed_to)}"],
        ["Date of issue", _utc(doc.issued_at)],
    ], wide))

    story += [Spacer(1, 5 * mm), _p("Results", heading)]
    rows = [["Quantity", "Value", "Expanded uncertainty U", "k", "p"]]
    for result in doc.results:
        value, expanded = result.printed()
        rows.append([result.name, value, expanded, f"{result.coverage_factor:.2f}",
                     f"{result.coverage_probability:.0%}"])
    story.append(_table(rows, [45 * mm, 42 * mm, 45 * mm, 18 * mm, 20 * mm]))
    for result in doc.results:
        value, expanded = result.printed()
        u_decimals = decimals_for(result.standard_uncertainty)
        story.append(Paragraph(
            f"{escape(result.name)}: <b>{escape(value)}</b> ± {escape(expanded)} "
            f"(k = {result.coverage_factor:.2f}); standard uncertainty u = "
            f"{result.standard_uncertainty:.{u_decimals}f} {escape(result.unit)}.", body))
    story.append(_p(doc.uncertainty_statement, body))
    for figure in doc.figures:
        story += [Spacer(1, 3 * mm), repetition_drawing(figure)]

    if doc.details:
        story += [Spacer(1, 4 * mm), _p("Measurement details", heading),
                  _table([[label, _p(text, body)] for label, text in doc.details], wide)]
    story += [Spacer(1, 4 * mm), _p("Ambient and environmental conditions", heading)]
    story.append(_table([[c.name, _p(c.text, body)] for c in doc.conditions], wide)
                 if doc.conditions else _p("None recorded.", body))
    story += [Spacer(1, 4 * mm), _p("Traceability", heading),
              _p(doc.traceability_statement, body)]
    if doc.standards:
        story.append(_table([["Standard", "Kind", "Certificate"]]
                            + [[_p(s.name, body), s.kind, _p(s.certificate or "—", body)]
                               for s in doc.standards], [65 * mm, 30 * mm, 75 * mm]))
    story += [Spacer(1, 4 * mm), _p("Statements", heading)]
    story += [_p(text, body) for text in doc.statements]
    story.append(KeepTogether([
        Spacer(1, 6 * mm),
        _p(f"Authorised by {doc.authorised_by} ({doc.authorised_role}), {_utc(doc.issued_at)}. "
           "The certificate's files are signed electronically (Ed25519); verify them at the "
           "laboratory's public verification page with the certificate number.", body),
        _p(f"Produced with Gausslab {doc.software_version}.", styles["Italic"]),
    ]))

    pdf.build(story, canvasmaker=_numbered_canvas(f"{doc.title} {doc.number}"))
    return buffer.getvalue()


def _numbered_canvas(label: str):
    """A canvas that writes ``label`` and "page x of y" on every page: the pages are kept
    until the document is complete, when y is known (reportlab's usual recipe)."""

    class NumberedCanvas(Canvas):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self._pages: list[dict] = []

        def showPage(self) -> None:
            self._pages.append(dict(self.__dict__))
            self._startPage()

        def save(self) -> None:
            for number, state in enumerate(self._pages, start=1):
                self.__dict__.update(state)
                self.setFont("Helvetica", 7.5)
                self.drawString(MARGIN, 12 * mm, label)
                self.drawRightString(A4[0] - MARGIN, 12 * mm,
                                     f"page {number} of {len(self._pages)}")
                super().showPage()
            super().save()

    return NumberedCanvas
