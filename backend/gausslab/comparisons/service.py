"""Comparisons: entries per measurand, E_n against each measurand's reference."""

import csv
import io

from sqlalchemy import func, select
from sqlalchemy.orm import Session, selectinload

from gausslab.audit import service as audit
from gausslab.auth.models import User
from gausslab.comparisons import schemas
from gausslab.comparisons.models import Comparison, ComparisonEntry
from gausslab.errors import Conflict, Invalid, NotFound
from gausslab.runs.models import Run
from gausslab.science.comparison import compare, expanded_at_k2

#: the columns of an imported CSV file (header row required; coverage_factor, is_reference,
#: note optional)
CSV_COLUMNS = ("measurand", "laboratory", "method", "value", "expanded_uncertainty")


def comparisons_query(q: str | None = None):
    query = select(Comparison).order_by(Comparison.created_at.desc(), Comparison.id.desc())
    if q:
        pattern = f"%{q.lower()}%"
        query = query.where(func.lower(Comparison.title).like(pattern)
                            | func.lower(Comparison.quantity).like(pattern))
    return query


def get_comparison(session: Session, comparison_id: int) -> Comparison:
    comparison = session.scalar(select(Comparison).where(Comparison.id == comparison_id)
                                .options(selectinload(Comparison.entries)))
    if comparison is None:
        raise NotFound(f"comparison {comparison_id} does not exist")
    return comparison


def create_comparison(session: Session, data: schemas.ComparisonCreate, *,
                      actor: User | None) -> Comparison:
    if session.scalar(select(Comparison.id).where(Comparison.title == data.title)):
        raise Conflict(f"a comparison titled {data.title!r} already exists")
    comparison = Comparison(title=data.title, quantity=data.quantity, unit=data.unit,
                            description=data.description, created_by=actor, entries=[])
    session.add(comparison)
    session.flush()
    audit.record(session, actor=actor, action="create", entity=comparison,
                 changes=data.model_dump(mode="json", exclude={"entries"}))
    for index, entry in enumerate(data.entries):
        add_entry(session, comparison, entry, actor=actor, where=f"entries.{index}")
    return comparison


def add_entry(session: Session, comparison: Comparison, data: schemas.EntryCreate, *,
              actor: User | None, where: str = "entry") -> ComparisonEntry:
    values = data.model_dump()
    if data.run_id is not None:
        run = session.get(Run, data.run_id)
        if run is None:
            raise Invalid(f"{where}.run_id: run {data.run_id} does not exist")
        if data.value is None:
            if run.result is None:
                raise Invalid(f"{where}.run_id: run {data.run_id} has no result; give the value")
            if run.result.unit != comparison.unit:
                raise Invalid(f"{where}.run_id: run {data.run_id} is in {run.result.unit}, the "
                              f"comparison in {comparison.unit}")
            values |= {"value": run.result.value,
                       "expanded_uncertainty": run.result.expanded_uncertainty,
                       "coverage_factor": run.result.coverage_factor}
    for name in ("value", "expanded_uncertainty"):
        if values[name] is None:
            raise Invalid(f"{where}.{name}: required (or give run_id of a solved run)")
    if data.is_reference and any(e.is_reference and e.measurand == data.measurand
                                 for e in comparison.entries):
        raise Invalid(f"{where}.is_reference: measurand {data.measurand!r} already has a "
                      "reference entry")
    entry = ComparisonEntry(comparison=comparison, **values)
    session.add(entry)
    session.flush()
    audit.record(session, actor=actor, action="create", entity=entry,
                 changes={"comparison_id": comparison.id} | values)
    return entry


def import_entries(session: Session, comparison: Comparison, content: bytes, *,
                   filename: str, actor: User | None) -> list[ComparisonEntry]:
    """Entries from a CSV file with a header row (:data:`CSV_COLUMNS`, then optionally
    coverage_factor, is_reference, note); nothing is stored if one row is bad."""
    try:
        text = content.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise Invalid(f"{filename}: not UTF-8 text") from None
    reader = csv.DictReader(io.StringIO(text))
    missing = [c for c in CSV_COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise Invalid(f"{filename}: the header lacks {', '.join(missing)} (expected "
                      f"{', '.join(CSV_COLUMNS)}[, coverage_factor, is_reference, note])")
    rows = []
    for line, row in enumerate(reader, start=2):
        try:
            rows.append(schemas.EntryCreate(
                measurand=row["measurand"], laboratory=row["laboratory"], method=row["method"],
                value=float(row["value"]), expanded_uncertainty=float(row["expanded_uncertainty"]),
                coverage_factor=float(row.get("coverage_factor") or 2.0),
                is_reference=(row.get("is_reference") or "").strip().lower()
                in ("1", "true", "yes"),
                note=row.get("note") or ""))
        except ValueError as error:  # a number that is not one, or a pydantic error
            reason = str(error).splitlines()
            raise Invalid(f"{filename} line {line}: {reason[-1].strip() if reason else error}"
                          ) from None
    if not rows:
        raise Invalid(f"{filename}: no entries after the header")
    return [add_entry(session, comparison, row, actor=actor, where=f"{filename} line {n}")
            for n, row in enumerate(rows, start=2)]


def _k2(entry: ComparisonEntry) -> float:
    return expanded_at_k2(expanded_uncertainty=entry.expanded_uncertainty,
                          coverage_factor=entry.coverage_factor)


def evaluate(comparison: Comparison) -> list[schemas.MeasurandComparison]:
    """Per measurand (in order of first entry): the reference and E_n of every other entry."""
    measurands: dict[str, list[ComparisonEntry]] = {}
    for entry in comparison.entries:
        measurands.setdefault(entry.measurand, []).append(entry)
    out = []
    for measurand, entries in measurands.items():
        reference = next((e for e in entries if e.is_reference), None)
        outcomes = []
        if reference is not None:
            for entry in entries:
                if entry is reference:
                    continue
                outcome = compare(
                    value=entry.value, expanded_uncertainty=entry.expanded_uncertainty,
                    coverage_factor=entry.coverage_factor, reference_value=reference.value,
                    reference_expanded_uncertainty=reference.expanded_uncertainty,
                    reference_coverage_factor=reference.coverage_factor)
                outcomes.append(schemas.EntryOutcome(
                    entry=schemas.EntryRead.model_validate(entry),
                    expanded_uncertainty_k2=_k2(entry), difference=outcome.difference,
                    relative_difference_ppm=(1e6 * outcome.relative_difference
                                             if reference.value else None),
                    normalised_error=outcome.normalised_error,
                    satisfactory=outcome.satisfactory, bands_overlap=outcome.bands_overlap))
        out.append(schemas.MeasurandComparison(
            measurand=measurand,
            reference=schemas.EntryRead.model_validate(reference) if reference else None,
            reference_expanded_uncertainty_k2=_k2(reference) if reference else None,
            outcomes=outcomes))
    return out


def detail(comparison: Comparison) -> schemas.ComparisonDetail:
    return schemas.ComparisonDetail(
        **schemas.ComparisonRead.model_validate(comparison).model_dump(),
        entries=[schemas.EntryRead.model_validate(e) for e in comparison.entries],
        measurands=evaluate(comparison))
