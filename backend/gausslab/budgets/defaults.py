"""The rows each procedure's budget has, and the built-in template (version 1) of each.

A row's ``source`` in a template says where a run's value is resolved from: the run's bound
instrument of a kind (``instrument:<kind>``: its accuracy specification), the certificate in
force of such an instrument (``certificate:<kind>``), the coil system's site (``site``: its
newest 5-minute ambient noise), the coil system's calibrated parameter set in force
(``parameters``), the solve itself (``type A (solve)``), or the template's own value
(``entered``). When the run has no such instrument, certificate, survey or parameter set,
the template's value is the default and the row's note says why.

The coil-constant, orthogonality and magnetometer solves consume the run's newest budget
(gausslab.runs.solving): GUM of the procedure's model at the run's mean readings with these
rows and the type A repeatability (coil constant and orthogonality also by Monte Carlo). The
ambient survey's budget is stored, resolved and editable, but its solve does not use it yet.
"""

from dataclasses import dataclass

from gausslab.budgets.schemas import BudgetRow
from gausslab.runs.models import Procedure

ENTERED = "entered"
SITE = "site"
PARAMETERS = "parameters"
TYPE_A = "type A (solve)"


def instrument(kind: str) -> str:
    return f"instrument:{kind}"


def certificate(kind: str) -> str:
    return f"certificate:{kind}"


@dataclass(frozen=True)
class RowSpec:
    """What a key of a procedure's budget is: its quantity, symbol and (fixed) unit, and the
    source a template may resolve it from (``entered`` is always allowed, except for the
    type A row, which only the solve computes)."""

    key: str
    quantity: str
    symbol: str
    unit: str
    source: str
    #: the row carries an estimate (``value``) the model needs, e.g. the shunt's R
    needs_value: bool = False

    @property
    def type_a(self) -> bool:
        return self.source == TYPE_A


def _specs(*specs: RowSpec) -> dict[str, RowSpec]:
    return {s.key: s for s in specs}


_CURRENT = RowSpec("current", "Current (the current source's readback)", "I", "A",
                   instrument("current_source"))
_MAGNETOMETER = RowSpec("magnetometer", "Magnetometer accuracy (offset common to all "
                        "readings)", "δB", "nT", instrument("overhauser"))
_AMBIENT = RowSpec("ambient_stability", "Ambient field stability within a step", "δB_E", "nT",
                   SITE)
_CONSTANTS = tuple(RowSpec(f"constant_{a}", f"Coil constant of axis {a}", f"S_{a}", "nT/A",
                           PARAMETERS) for a in "XYZ")
_ANGLES = tuple(RowSpec(f"angle_{p}", f"Angle between axes {p[0]} and {p[1]}", f"α_{p}", "deg",
                        PARAMETERS) for p in ("XY", "XZ", "YZ"))

ROWS: dict[Procedure, dict[str, RowSpec]] = {
    Procedure.coil_constant: _specs(
        RowSpec("voltmeter", "Voltmeter reading over the shunt", "V", "V",
                instrument("voltmeter")),
        RowSpec("shunt", "Shunt resistance", "R", "Ω", certificate("shunt"), needs_value=True),
        _CURRENT, _MAGNETOMETER, _AMBIENT,
        RowSpec("repeatability", "Repeatability of the mean constant (type A)", "s/√n_eff",
                "nT/A", TYPE_A),
    ),
    Procedure.orthogonality: _specs(
        _CURRENT, _MAGNETOMETER, _AMBIENT, *_CONSTANTS,
        RowSpec("repeatability", "Repeatability of the mean angle (type A)", "s/√n_eff", "deg",
                TYPE_A),
    ),
    Procedure.magnetometer: _specs(
        _CURRENT, _MAGNETOMETER, _AMBIENT, *_CONSTANTS, *_ANGLES,
        RowSpec("repeatability", "Repeatability of the mean sensitivity (type A)", "s/√n_eff",
                "1", TYPE_A),
    ),
    Procedure.ambient_survey: _specs(
        _MAGNETOMETER,
        RowSpec("resolution", "Magnetometer resolution", "δB_res", "nT", ENTERED),
        RowSpec("repeatability", "Variation between windows (type A)", "s", "nT", TYPE_A),
    ),
}

#: coil constant: the current is measured over a shunt (these rows) or read back (current)
SHUNT_PATH = ("voltmeter", "shunt")
READBACK_PATH = ("current",)


def _row(spec: RowSpec, note: str, **values) -> BudgetRow:
    return BudgetRow(key=spec.key, quantity=spec.quantity, symbol=spec.symbol, unit=spec.unit,
                     source=spec.source, note=note, **values)


def _default_rows(procedure: Procedure) -> list[BudgetRow]:
    defaults = {
        "voltmeter": {
            "distribution": "rectangular",
            "accuracy": [{"kind": "ppm_of_reading", "ppm": 8},
                         {"kind": "ppm_of_range", "ppm": 0.3, "range": 1, "unit": "V"}],
            "note": "a DVM on its 1 V range, ±(8 ppm of reading + 0.3 ppm of range) (3458A, "
                    "thesis 3.5)"},
        "shunt": {
            "distribution": "normal", "value": 1.0, "expanded_uncertainty": 2e-6,
            "coverage_factor": 2.0,
            "note": "a 1 Ω standard resistor, U = 2 µΩ (k = 2); the shunt's certificate in "
                    "force replaces it"},
        "current": {
            "distribution": "rectangular",
            "accuracy": [{"kind": "ppm_of_reading", "ppm": 300},
                         {"kind": "ppm_of_range", "ppm": 100, "range": 1, "unit": "A"}],
            "note": "a precision current source's readback, ±(300 ppm of reading + 100 ppm "
                    "of its 1 A range)"},
        "magnetometer": {
            "distribution": "rectangular", "half_width": 0.1,
            "note": "an Overhauser magnetometer's absolute accuracy, ±0.1 nT (GSM-19)"},
        "ambient_stability": {
            "distribution": "rectangular", "half_width": 1.0,
            "note": "a quiet site: ±1 nT within a step (thesis: Niemegk 0.1, PTB 2, "
                    "Pruhonice 5 nT)"},
        "resolution": {
            "distribution": "rectangular", "half_width": 0.005,
            "note": "a reading resolved to 0.01 nT: ±half a digit"},
        "repeatability": {
            "distribution": "normal",
            "note": "computed by the solve: s/√n_eff of the repetitions, with n_eff − 1 "
                    "degrees of freedom (not editable)"},
    }
    for spec in (*_CONSTANTS, *_ANGLES):
        defaults[spec.key] = (
            {"distribution": "normal", "standard_uncertainty": 5.0,
             "note": "about 100 ppm of a constant of 50 000 nT/A (the approximate constant "
                     "when no calibrated one)"}
            if spec.unit == "nT/A" else
            {"distribution": "normal", "standard_uncertainty": 0.01,
             "note": "0.01° (90° when no calibrated angle)"})
    out = []
    for spec in ROWS[procedure].values():
        values = dict(defaults[spec.key])
        out.append(_row(spec, values.pop("note"), **values))
    return out


_NAMES = {
    Procedure.coil_constant: "Coil constant: voltmeter over a shunt (or the current "
                             "source's readback), magnetometer, ambient, type A",
    Procedure.orthogonality: "Orthogonality: current, magnetometer, ambient, coil constants, "
                             "type A",
    Procedure.magnetometer: "Magnetometer in the coil system: current, reference "
                            "magnetometer, ambient, coil constants and angles, type A",
    Procedure.ambient_survey: "Ambient survey: magnetometer accuracy and resolution, type A",
}


def builtin_template(procedure: Procedure) -> dict:
    """Version 1 of the procedure's template: name, rows (as stored) and note."""
    return {"name": _NAMES[procedure],
            "rows": [r.model_dump(mode="json") for r in _default_rows(procedure)],
            "note": "built-in defaults: each value is replaced by the run's instrument, "
                    "certificate, site or parameter set named in its source, when there is one"}
