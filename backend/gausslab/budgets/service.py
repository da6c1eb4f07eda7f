"""Budget templates and run budgets: versions, the resolution of a run's budget from its
instruments, certificates in force, site and coil parameters, and the rows' checks.

Both kinds of record are history (the database refuses UPDATE and DELETE): every edit is a
new version. The built-in templates are stored as version 1 the first time templates are
read; a run's budget version 1 is resolved from the newest template the first time it is
read (or by the solve, if nobody read it). Two requests doing either at once are decided by
the unique (procedure, version) or (run_id, version) constraint; the loser reads the
winner's row.
"""

import math
from collections.abc import Callable, Iterable, Sequence
from datetime import UTC
from typing import Any, TypeVar

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, selectinload

from gausslab.audit import service as audit
from gausslab.auth.models import User
from gausslab.budgets import defaults
from gausslab.budgets.defaults import ROWS, TYPE_A, RowSpec
from gausslab.budgets.models import BudgetTemplate, RunBudget
from gausslab.budgets.schemas import (
    VALUE_FIELDS,
    BudgetRow,
    BudgetTemplateCreate,
    RunBudgetCreate,
    RunBudgetRead,
)
from gausslab.errors import Conflict, Invalid, NotFound
from gausslab.lab import accuracy
from gausslab.lab.models import Instrument, InstrumentCertificate, SiteSurvey
from gausslab.pagination import Page, PageParams
from gausslab.runs.models import Procedure, Run, RunState, run_instruments

#: a run's budget may be edited until its solve starts
EDITABLE_STATES = frozenset({RunState.draft, RunState.queued, RunState.running,
                             RunState.paused, RunState.acquired})
#: states in which a run will never be solved
UNSOLVED_END_STATES = frozenset({RunState.aborted, RunState.failed})
#: the units a certificate states a resistance in
#: (lower case: both the Greek capital omega and the ohm sign U+2126 lower to ω)
OHM_UNITS = frozenset({"ohm", "\u03c9"})

T = TypeVar("T")


def _first_or_retry(session: Session, find: Callable[[], T | None],
                    make: Callable[[], T]) -> T:
    """The record ``find`` returns; if none, the one ``make`` adds (flushed in a savepoint).
    When a concurrent request stored it first (unique constraint), read theirs."""
    if (found := find()) is not None:
        return found
    try:
        with session.begin_nested():
            made = make()
            session.flush()
    except IntegrityError:  # another request stored it first: read it
        if (found := find()) is not None:
            return found
        raise
    return made


# --- templates ---------------------------------------------------------------------------


def ensure_builtin_templates(session: Session) -> None:
    """Store version 1 (the built-in defaults) of every procedure that has none yet."""
    have = set(session.scalars(select(BudgetTemplate.procedure)
                               .where(BudgetTemplate.version == 1)))
    for procedure in Procedure:
        if procedure.value in have:
            continue

        def find(procedure=procedure) -> BudgetTemplate | None:
            return session.scalar(select(BudgetTemplate).where(
                BudgetTemplate.procedure == procedure.value, BudgetTemplate.version == 1))

        def make(procedure=procedure) -> BudgetTemplate:
            template = BudgetTemplate(procedure=procedure.value, version=1,
                                      **defaults.builtin_template(procedure))
            session.add(template)
            session.flush()
            audit.record(session, actor=None, action="create", entity=template, changes={
                "procedure": procedure.value, "version": 1, "builtin": True,
                "name": template.name, "rows": template.rows, "note": template.note})
            return template

        _first_or_retry(session, find, make)


def templates_query(*, procedure: Procedure | None = None, all_versions: bool = False):
    """Templates by procedure, newest version first; by default only the newest of each."""
    query = select(BudgetTemplate).options(selectinload(BudgetTemplate.created_by))
    if procedure is not None:
        query = query.where(BudgetTemplate.procedure == procedure.value)
    if not all_versions:
        newest = (select(BudgetTemplate.procedure, func.max(BudgetTemplate.version)
                         .label("version")).group_by(BudgetTemplate.procedure).subquery())
        query = query.join(newest, (newest.c.procedure == BudgetTemplate.procedure)
                           & (newest.c.version == BudgetTemplate.version))
    return query.order_by(BudgetTemplate.procedure, BudgetTemplate.version.desc())


def get_template(session: Session, template_id: int) -> BudgetTemplate:
    ensure_builtin_templates(session)
    template = session.get(BudgetTemplate, template_id)
    if template is None:
        raise NotFound(f"budget template {template_id} does not exist")
    return template


def newest_template(session: Session, procedure: str) -> BudgetTemplate:
    ensure_builtin_templates(session)
    return session.scalars(select(BudgetTemplate)
                           .where(BudgetTemplate.procedure == procedure)
                           .order_by(BudgetTemplate.version.desc()).limit(1)).one()


def create_template(session: Session, data: BudgetTemplateCreate, *,
                    actor: User) -> BudgetTemplate:
    """The next version of the procedure's template (audited)."""
    current = newest_template(session, data.procedure.value)
    if data.based_on_version != current.version:
        raise _stale_template(data.procedure, data.based_on_version, current.version)
    rows = check_rows(data.procedure, data.rows, template=True)
    template = BudgetTemplate(procedure=data.procedure.value, version=current.version + 1,
                              name=data.name, rows=rows, note=data.note,
                              created_by_id=actor.id)
    session.add(template)
    try:
        session.flush()
    except IntegrityError:  # another version was stored at the same time
        session.rollback()
        raise _stale_template(data.procedure, data.based_on_version,
                              current.version + 1) from None
    audit.record(session, actor=actor, action="create", entity=template, changes={
        "procedure": data.procedure.value, "version": template.version,
        "based_on_version": data.based_on_version, "name": data.name, "note": data.note,
        "rows": _row_changes(current.rows, rows)})
    return template


def _stale_template(procedure: Procedure, read: int, newest: int) -> Conflict:
    return Conflict(f"version: the {procedure.value} budget template is at version {newest} "
                    f"since you read version {read}; reload it and apply your change again")


# --- rows: the checks --------------------------------------------------------------------


def _given(row: BudgetRow) -> list[str]:
    return [name for name in ("half_width", "standard_uncertainty", "expanded_uncertainty",
                              "accuracy") if getattr(row, name) is not None]


def _check_row(i: int, row: BudgetRow, spec: RowSpec, procedure: Procedure, *,
               template: bool) -> dict[str, Any]:
    at = f"rows.{i}"
    if row.unit and row.unit != spec.unit:
        raise Invalid(f"{at}.unit: the {spec.key} row is in {spec.unit}, not {row.unit!r}")
    out = row.model_copy(update={"quantity": row.quantity or spec.quantity,
                                 "symbol": row.symbol or spec.symbol, "unit": spec.unit})
    given = _given(row)
    if spec.type_a:
        if given or row.value is not None or row.coverage_factor is not None:
            raise Invalid(f"{at}: the {spec.key} row is computed by the solve (type A); give "
                          "it no value, uncertainty or accuracy")
        if row.distribution != "normal":
            raise Invalid(f"{at}.distribution: the {spec.key} row (type A) is normal (a "
                          f"t-distribution in Monte Carlo), not {row.distribution}")
        return out.model_copy(update={"source": TYPE_A}).model_dump(mode="json")
    if not given:
        raise Invalid(f"{at}: the {spec.key} row states no uncertainty; give half_width, "
                      "standard_uncertainty, expanded_uncertainty (with coverage_factor) or "
                      "accuracy")
    if len(given) > 1:
        raise Invalid(f"{at}: give one of half_width, standard_uncertainty, "
                      f"expanded_uncertainty or accuracy, not {' and '.join(given)}")
    form = given[0]
    if row.coverage_factor is not None and form != "expanded_uncertainty":
        raise Invalid(f"{at}.coverage_factor: a coverage factor goes with an "
                      "expanded_uncertainty only")
    if form == "half_width" and row.distribution == "normal":
        raise Invalid(f"{at}.distribution: a half-width bounds a rectangular, triangular or "
                      "arcsine distribution; for a normal one give standard_uncertainty or "
                      "expanded_uncertainty")
    if form == "expanded_uncertainty":
        if row.distribution != "normal":
            raise Invalid(f"{at}.distribution: an expanded uncertainty with its coverage "
                          f"factor states a normal distribution, not {row.distribution}")
        if row.coverage_factor is None:
            out = out.model_copy(update={"coverage_factor": 2.0})
    if form == "accuracy":
        try:
            accuracy.standard_uncertainty(row.accuracy, 1.0, unit=spec.unit)
        except ValueError as exc:
            raise Invalid(f"{at}.accuracy: {exc}") from None
    if spec.needs_value and row.value is None:
        raise Invalid(f"{at}.value: the {spec.key} row needs its estimate: "
                      f"the {spec.quantity.lower()} in {spec.unit}")
    if spec.needs_value and not row.value > 0:
        raise Invalid(f"{at}.value: the {spec.quantity.lower()} must be > 0 {spec.unit}, got "
                      f"{row.value}")
    if template and row.source not in (defaults.ENTERED, spec.source):
        raise Invalid(f"{at}.source: the {spec.key} row is resolved from {spec.source!r} or "
                      f"taken as entered ({defaults.ENTERED!r}), not {row.source!r}")
    return out.model_dump(mode="json")


def allowed_key_sets(procedure: Procedure, run: Run | None) -> list[set[str]]:
    """The sets of keys a budget may have: a template all of the procedure's; a run's budget
    the ones its model uses (coil constant: the voltmeter over a shunt, or the current
    source's readback; orthogonality: the constants of its two axes)."""
    keys = set(ROWS[procedure])
    if run is None:
        return [keys]
    if procedure == Procedure.coil_constant:
        return [keys - set(defaults.READBACK_PATH), keys - set(defaults.SHUNT_PATH)]
    if procedure == Procedure.orthogonality:
        return [{k for k in keys if not k.startswith("constant_")}
                | {f"constant_{a}" for a in run.axes}]
    return [keys]


def check_rows(procedure: Procedure, rows: Sequence[BudgetRow], *, template: bool,
               run: Run | None = None) -> list[dict[str, Any]]:
    """The rows as stored, or :class:`Invalid` naming the row and field that is wrong."""
    specs = ROWS[procedure]
    out, seen = [], set()
    for i, row in enumerate(rows):
        spec = specs.get(row.key)
        if spec is None:
            raise Invalid(f"rows.{i}.key: {row.key!r} is not a row of the {procedure.value} "
                          f"budget; its rows are {', '.join(specs)}")
        if row.key in seen:
            raise Invalid(f"rows.{i}.key: {row.key!r} is given twice")
        seen.add(row.key)
        out.append(_check_row(i, row, spec, procedure, template=template))
    allowed = allowed_key_sets(procedure, None if template else run)
    if seen not in allowed:
        closest = min(allowed, key=lambda keys: len(keys ^ seen))
        missing, extra = sorted(closest - seen), sorted(seen - closest)
        what = "template" if template else f"budget of run {run.id}"
        problems = ([f"missing {', '.join(missing)}"] if missing else []) + \
                   ([f"{', '.join(extra)} not used here"] if extra else [])
        alternatives = " or ".join("{" + ", ".join(sorted(k)) + "}" for k in allowed)
        raise Invalid(f"rows: the {procedure.value} {what} has the rows {alternatives}; "
                      + "; ".join(problems))
    return out


def _row_changes(before: Iterable[dict], after: Iterable[dict]) -> dict[str, Any]:
    """Per key, the fields that changed (``{"before", "after"}``); added and removed rows."""
    old, new = {r["key"]: r for r in before}, {r["key"]: r for r in after}
    changes: dict[str, Any] = {}
    for key in dict.fromkeys([*old, *new]):
        if key not in new:
            changes[key] = "removed"
        elif key not in old:
            changes[key] = {"added": new[key]}
        elif diff := audit.diff(old[key], new[key]):
            changes[key] = diff
    return changes


# --- rows: the uncertainty of a reading --------------------------------------------------

#: a distribution's half-width per unit of standard uncertainty (GUM 4.3.7–4.3.9)
HALF_WIDTH_PER_U = {"rectangular": math.sqrt(3.0), "triangular": math.sqrt(6.0),
                    "arcsine": math.sqrt(2.0), "normal": 1.0}


def standard_uncertainty(row: dict[str, Any], *, reading: float) -> float:
    """u of one reading ``reading`` (in the row's unit) as a (checked) row states it."""
    if row.get("standard_uncertainty") is not None:
        return float(row["standard_uncertainty"])
    if row.get("expanded_uncertainty") is not None:
        return float(row["expanded_uncertainty"]) / float(row.get("coverage_factor") or 2.0)
    if row.get("half_width") is not None:
        return float(row["half_width"]) / HALF_WIDTH_PER_U[row["distribution"]]
    if row.get("accuracy"):
        return accuracy.standard_uncertainty(row["accuracy"], reading, unit=row["unit"])
    raise ValueError(f"budget row {row['key']} states no uncertainty")


def scale(row: dict[str, Any], *, reading: float) -> float:
    """The scale of the row's distribution at ``reading``: u for a normal one, the
    half-width otherwise (the ``scale`` of gausslab.science.measurement.Input)."""
    return standard_uncertainty(row, reading=reading) * HALF_WIDTH_PER_U[row["distribution"]]


# --- a run's budget: resolution ----------------------------------------------------------


def _fmt(x: float) -> str:
    return f"{x:.6g}"


class _Resolver:
    """Resolves a template's rows for one run (instruments, certificates, site, parameters)."""

    def __init__(self, session: Session, run: Run) -> None:
        self.session, self.run = session, run
        self.by_kind: dict[str, list[Instrument]] = {}
        for instrument in run.instruments:
            self.by_kind.setdefault(instrument.kind, []).append(instrument)
        self.recorded = dict(session.execute(
            select(run_instruments.c.instrument_id, run_instruments.c.certificate_id)
            .where(run_instruments.c.run_id == run.id)).all())
        self.on = run.created_at.astimezone(UTC).date()

    # what the run has
    def instrument(self, kind: str) -> Instrument | None:
        found = self.by_kind.get(kind) or []
        return found[0] if found else None

    def certificate(self, instrument: Instrument) -> InstrumentCertificate | None:
        """The certificate in force the run recorded; else the newest calibrated on or before
        the day the run was created."""
        if (certificate_id := self.recorded.get(instrument.id)) is not None:
            return self.session.get(InstrumentCertificate, certificate_id)
        return self.session.scalar(
            select(InstrumentCertificate)
            .where(InstrumentCertificate.instrument_id == instrument.id,
                   InstrumentCertificate.calibration_date <= self.on)
            .order_by(InstrumentCertificate.calibration_date.desc(),
                      InstrumentCertificate.id.desc()).limit(1))

    def resistance(self) -> tuple[InstrumentCertificate, dict] | None:
        shunt = self.instrument("shunt")
        certificate = self.certificate(shunt) if shunt is not None else None
        if certificate is None:
            return None
        value = next((v for v in certificate.values
                      if str(v.get("unit", "")).strip().lower() in OHM_UNITS), None)
        return (certificate, value) if value is not None else None

    def shunt_path(self) -> bool:
        return self.instrument("voltmeter") is not None and self.instrument("shunt") is not None

    def nominal_reading(self, key: str) -> float | None:
        """The reading a spec is shown at in the note: the planned current (over the
        shunt's R), the site's field."""
        current = self.run.parameters.get("current_a")
        if isinstance(current, list):
            current = max((abs(float(c)) for c in current), default=None)
        if key == "current":
            return float(current) if current else None
        if key == "voltmeter" and current:
            found = self.resistance()
            return float(current) * (float(found[1]["value"]) if found else 1.0)
        if key == "magnetometer":
            site = self.run.coil_system.site
            ambient = site.ambient if site is not None else None
            return ambient["magnitude_nt"] if ambient else None
        return None

    # the rows
    def rows(self, template: BudgetTemplate) -> list[dict[str, Any]]:
        procedure = Procedure(template.procedure)
        keys = set(ROWS[procedure])
        if procedure == Procedure.coil_constant:
            dropped = defaults.READBACK_PATH if self.shunt_path() else defaults.SHUNT_PATH
            keys -= set(dropped)
        elif procedure == Procedure.orthogonality:
            keys = {k for k in keys if not k.startswith("constant_")} \
                | {f"constant_{a}" for a in self.run.axes}
        out = []
        for row in template.rows:
            if row["key"] in keys:
                out.append(self.row(row, ROWS[procedure][row["key"]], template))
        return out

    def row(self, row: dict[str, Any], spec: RowSpec, template: BudgetTemplate
            ) -> dict[str, Any]:
        source = row.get("source") or defaults.ENTERED
        if source == TYPE_A:
            return row
        if source == defaults.ENTERED:
            return row | {"note": f"entered in the template (version {template.version})"
                                  + (f": {row['note']}" if row.get("note") else "")}
        kind = source.split(":", 1)[1] if ":" in source else ""
        if source.startswith("instrument:"):
            resolved, why = self.from_instrument(row, kind)
        elif source.startswith("certificate:"):
            resolved, why = self.from_certificate(row, kind)
        elif source == defaults.SITE:
            resolved, why = self.from_site(row)
        elif source == defaults.PARAMETERS:
            resolved, why = self.from_parameters(row, spec)
        else:  # not reachable for a checked template
            resolved, why = None, f"unknown source {source!r}"
        if resolved is not None:
            return resolved
        default = row | {"source": defaults.ENTERED,
                         "note": f"template default: {why}"
                                 + (f"; {row['note']}" if row.get("note") else "")}
        if spec.key == "current" and self.run.procedure == Procedure.coil_constant:
            default["note"] += "; " + self.readback_note()
        return default

    def readback_note(self) -> str:
        missing = [k for k in ("voltmeter", "shunt") if self.instrument(k) is None]
        return (f"no {' and no '.join(missing)} bound to the run: the current is the source's "
                "readback (solved with coil_constant_model, the readback in place of the "
                "voltmeter reading over a unit shunt)")

    def from_instrument(self, row: dict, kind: str) -> tuple[dict | None, str]:
        instrument = self.instrument(kind)
        if instrument is None:
            return None, f"no {kind.replace('_', ' ')} bound to the run"
        if not instrument.accuracy:
            return None, f"{instrument.label} has no accuracy specification"
        terms = instrument.accuracy
        unit = row["unit"]
        reading = self.nominal_reading(row["key"])
        try:
            u = accuracy.standard_uncertainty(terms, reading or 1.0, unit=unit)
        except ValueError as exc:
            return None, f"{instrument.label}'s accuracy does not apply ({exc})"
        normal = all(t.get("distribution", "rectangular") == "normal" for t in terms)
        note = f"{instrument.label} accuracy {accuracy.describe(terms)}"
        stated = (f"u = {_fmt(u)} {unit}" if normal else
                  f"±{_fmt(accuracy.half_width(terms, reading or 1.0, unit=unit))} {unit}")
        if any(t["kind"] == "ppm_of_reading" for t in terms):  # depends on the reading
            if reading:
                note += f": {stated} at {_fmt(reading)} {unit}"
            if row["key"] in ("voltmeter", "current"):
                note += " (evaluated at each reading when solved)"
        elif not (len(terms) == 1 and terms[0]["kind"] == "absolute"
                  and terms[0]["unit"] == unit and not normal):
            note += f": {stated}"
        also = [i.label for i in self.by_kind.get(kind, [])[1:]]
        if also:
            note += (f"; also bound: {', '.join(also)} (this row takes the first one's "
                     "specification)")
        if row["key"] == "current" and self.run.procedure == Procedure.coil_constant:
            note += "; " + self.readback_note()
        resolved = _cleared(row) | {"distribution": "normal" if normal else "rectangular",
                                    "accuracy": terms, "source": f"instrument:{kind}",
                                    "note": note}
        return resolved, ""

    def from_certificate(self, row: dict, kind: str) -> tuple[dict | None, str]:
        instrument = self.instrument(kind)
        if instrument is None:
            return None, f"no {kind.replace('_', ' ')} bound to the run"
        certificate = self.certificate(instrument)
        if certificate is None:
            return None, f"{instrument.label} has no certificate in force on {self.on}"
        found = self.resistance() if kind == "shunt" else None
        if found is None:
            return None, (f"certificate {certificate.certificate_number} of {instrument.label} "
                          f"states no value in {row['unit']}")
        _, value = found
        k = float(value.get("coverage_factor") or 2.0)
        resolved = _cleared(row) | {
            "distribution": "normal", "value": float(value["value"]),
            "expanded_uncertainty": float(value["expanded_uncertainty"]), "coverage_factor": k,
            "source": f"certificate:{kind}",
            "note": f"{instrument.label}: certificate {certificate.certificate_number} of "
                    f"{certificate.issuer} (calibrated {certificate.calibration_date}): "
                    f"{value.get('quantity', 'R')} = {_fmt(float(value['value']))} Ω, "
                    f"U = {_fmt(float(value['expanded_uncertainty']))} Ω (k = {k:g})"}
        return resolved, ""

    def from_site(self, row: dict) -> tuple[dict | None, str]:
        system = self.run.coil_system
        site = system.site
        if site is None:
            return None, f"coil system {system.name!r} has no site"
        survey = self.session.scalar(
            select(SiteSurvey).where(SiteSurvey.site_id == site.id,
                                     SiteSurvey.noise_peak_to_peak_nt.is_not(None))
            .order_by(SiteSurvey.measured_at.desc(), SiteSurvey.id.desc()).limit(1))
        if survey is None:
            return None, f"site {site.name!r} has no survey with the ambient noise"
        pp = float(survey.noise_peak_to_peak_nt)
        resolved = _cleared(row) | {
            "distribution": "rectangular", "half_width": pp / 2.0, "source": defaults.SITE,
            "note": f"site {site.name!r}, survey of {survey.measured_at.date()} "
                    f"({survey.source}): largest 5-minute peak-to-peak {_fmt(pp)} nT → "
                    f"±{_fmt(pp / 2)} nT"}
        return resolved, ""

    def from_parameters(self, row: dict, spec: RowSpec) -> tuple[dict | None, str]:
        system = self.run.coil_system
        name = spec.key.split("_", 1)[1]
        parameters = system.current_parameters
        values = {} if parameters is None else (
            parameters.constants if spec.key.startswith("constant_") else parameters.angles)
        if name not in values:
            what = (f"the approximate constant of axis {name}"
                    if spec.key.startswith("constant_") else "90°")
            why = (f"coil system {system.name!r} has no calibrated parameter set"
                   if parameters is None else
                   f"parameter set version {parameters.version} has no {spec.key}")
            return None, f"{why}; value: {what}"
        entry = values[name]
        resolved = _cleared(row) | {
            "distribution": "normal", "value": float(entry["value"]),
            "standard_uncertainty": float(entry["standard_uncertainty"]),
            "source": defaults.PARAMETERS,
            "note": f"parameter set version {parameters.version} of {system.name!r} (approved "
                    f"{parameters.approved_at.date()}): {_fmt(float(entry['value']))} ± "
                    f"{_fmt(float(entry['standard_uncertainty']))} {spec.unit}"}
        return resolved, ""


def _cleared(row: dict[str, Any]) -> dict[str, Any]:
    """The row without any value or uncertainty (to be stated from one source)."""
    return row | {name: None for name in VALUE_FIELDS if name != "distribution"}


def _default_value(run: Run, row: dict[str, Any]) -> dict[str, Any]:
    """A parameter row resolved to its template default gets the approximate value."""
    key = row["key"]
    if row.get("source") != defaults.ENTERED or row.get("value") is not None:
        return row
    if key.startswith("constant_"):
        axis = run.coil_system.axis(key.split("_", 1)[1])
        return row | {"value": axis.approx_constant_nt_per_a} if axis is not None else row
    if key.startswith("angle_"):
        return row | {"value": 90.0}
    return row


def resolve_rows(session: Session, run: Run, template: BudgetTemplate) -> list[dict[str, Any]]:
    """The template's rows with the values of this run's instruments, certificates in force,
    site and coil parameters; each note says where its value came from."""
    resolver = _Resolver(session, run)
    return [BudgetRow.model_validate(_default_value(run, row)).model_dump(mode="json")
            for row in resolver.rows(template)]


# --- a run's budget: versions ------------------------------------------------------------


def get_run(session: Session, run_id: int, *, lock: bool = False) -> Run:
    query = select(Run).where(Run.id == run_id)
    if lock:  # the solve moves the run to solving under this lock: no edit slips past it
        query = query.with_for_update().execution_options(populate_existing=True)
    run = session.scalar(query)
    if run is None:
        raise NotFound(f"run {run_id} does not exist")
    return run


def newest_run_budget(session: Session, run_id: int) -> RunBudget | None:
    return session.scalar(select(RunBudget).where(RunBudget.run_id == run_id)
                          .order_by(RunBudget.version.desc()).limit(1))


def run_budget(session: Session, run: Run, *, actor: User | None) -> RunBudget:
    """The run's newest budget; version 1 resolved from the newest template if it has none."""

    def make() -> RunBudget:
        template = newest_template(session, run.procedure)
        budget = RunBudget(run_id=run.id, version=1, template_id=template.id,
                           rows=resolve_rows(session, run, template),
                           note=f"resolved from template version {template.version}",
                           created_by_id=actor.id if actor else None)
        session.add(budget)
        session.flush()
        audit.record(session, actor=actor, action="create", entity=budget, changes={
            "run_id": run.id, "version": 1, "template_id": template.id,
            "template_version": template.version, "rows": budget.rows,
            "resolved": True})
        return budget

    ensure_builtin_templates(session)
    return _first_or_retry(session, lambda: newest_run_budget(session, run.id), make)


def editable(run: Run) -> bool:
    return run.state in EDITABLE_STATES


def read(budget: RunBudget, run: Run) -> RunBudgetRead:
    return RunBudgetRead.model_validate(budget).model_copy(update={"editable": editable(run)})


def run_budget_versions(session: Session, run: Run, params: PageParams, *,
                        actor: User | None) -> Page[RunBudgetRead]:
    """The run's budget versions, oldest first."""
    run_budget(session, run, actor=actor)
    query = (select(RunBudget).where(RunBudget.run_id == run.id)
             .options(selectinload(RunBudget.template), selectinload(RunBudget.created_by)))
    total = session.scalar(select(func.count()).select_from(query.subquery())) or 0
    items = session.scalars(query.order_by(RunBudget.version)
                            .limit(params.limit).offset(params.offset)).all()
    return Page[RunBudgetRead](items=[read(b, run) for b in items], total=total,
                               limit=params.limit, offset=params.offset)


def _fixed(run: Run) -> Conflict:
    if run.state in UNSOLVED_END_STATES:
        return Conflict(f"run {run.id} is {run.state} and will not be solved; its budget is "
                        "fixed")
    return Conflict(f"the run is solved; its budget is fixed (run {run.id} is {run.state})")


def _stale_budget(run: Run, read_version: int, newest: int) -> Conflict:
    return Conflict(f"version: the budget of run {run.id} is at version {newest} "
                    f"since you read version {read_version}; reload it and apply your change "
                    "again")


def _sourced(procedure: Procedure, rows: list[dict[str, Any]], previous: list[dict[str, Any]],
             *, actor: User, version: int) -> list[dict[str, Any]]:
    """A row whose value or uncertainty changed (or that is new) becomes ``entered``, with a
    note saying who entered it unless the note was changed too; an unchanged one keeps its
    source (and its note, unless a new one is given)."""
    before = {r["key"]: r for r in previous}
    out = []
    for row in rows:
        old = before.get(row["key"])
        if ROWS[procedure][row["key"]].type_a:  # checked: source "type A (solve)", no values
            out.append(row)
            continue
        changed = old is None or any(row.get(f) != old.get(f) for f in VALUE_FIELDS)
        if not changed:
            out.append(row | {"source": old["source"],
                              "note": row["note"] or old["note"]})
            continue
        note = row["note"] if row["note"] and (old is None or row["note"] != old["note"]) \
            else f"entered by {actor.email} in budget version {version}"
        out.append(row | {"source": defaults.ENTERED, "note": note})
    return out


def create_run_budget_version(session: Session, run_id: int, data: RunBudgetCreate, *,
                              actor: User) -> tuple[RunBudget, Run]:
    """The run budget's next version (before the solve starts; audited)."""
    run = get_run(session, run_id, lock=True)
    if not editable(run):
        raise _fixed(run)
    current = newest_run_budget(session, run.id)
    if current is None:
        raise Conflict(f"version: run {run.id} has no budget yet; read it (GET "
                       f"/runs/{run.id}/budget) and edit that version")
    if data.version != current.version:
        raise _stale_budget(run, data.version, current.version)
    procedure = Procedure(run.procedure)
    rows = check_rows(procedure, data.rows, template=False, run=run)
    rows = _sourced(procedure, rows, current.rows, actor=actor, version=current.version + 1)
    budget = RunBudget(run_id=run.id, version=current.version + 1,
                       template_id=current.template_id, rows=rows, note=data.note,
                       created_by_id=actor.id)
    session.add(budget)
    try:
        session.flush()
    except IntegrityError:  # another version was stored at the same time
        session.rollback()
        raise _stale_budget(run, data.version, current.version + 1) from None
    audit.record(session, actor=actor, action="create", entity=budget, changes={
        "run_id": run.id, "version": budget.version, "based_on_version": data.version,
        "note": data.note, "rows": _row_changes(current.rows, rows)})
    return budget, run
