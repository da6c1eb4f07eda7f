import functools
import hashlib
import math
import re
from datetime import date, timedelta
from typing import Any

import numpy as np
from pydantic import ValidationError
from sqlalchemy import and_, or_, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, defer, selectinload

from gausslab.audit import service as audit
from gausslab.auth.models import User
from gausslab.errors import Conflict, Invalid, NotFound, TooLarge
from gausslab.lab.models import (
    CoilAxis,
    CoilParameterSet,
    CoilSystem,
    Instrument,
    InstrumentCertificate,
    Site,
    SiteSurvey,
)
from gausslab.lab.schemas import (
    CIRCULAR_KINDS,
    DUE_SOON_DAYS,
    AngleValue,
    CalibrationState,
    CoilGeometry,
    CoilSystemCreate,
    CoilSystemKind,
    CoilSystemUpdate,
    ConstantValue,
    Covariance,
    InstrumentBase,
    InstrumentCertificateCreate,
    InstrumentKind,
    InstrumentStatus,
    InstrumentUpdate,
    MapPlane,
    ParameterSetCreate,
    ParameterSetFromRuns,
    ParameterValue,
    SiteCreate,
    SiteSurveyCreate,
    SiteUpdate,
    SurveySource,
    check_geometry,
    utc_today,
)
from gausslab.runs import plans
from gausslab.runs.models import Procedure, Run, RunState, run_instruments
from gausslab.science import homogeneity


# --- sites -------------------------------------------------------------------------------
def sites_query(q: str | None = None):
    """Sites by name; ``q``: a case-insensitive part of the name or location."""
    query = select(Site).options(selectinload(Site.surveys)).order_by(Site.name)
    if q:
        query = query.where(or_(Site.name.icontains(q, autoescape=True),
                                Site.location.icontains(q, autoescape=True)))
    return query


def get_site(session: Session, site_id: int) -> Site:
    site = session.get(Site, site_id)
    if site is None:
        raise NotFound(f"site {site_id} does not exist")
    return site


def _site_name_free(session: Session, name: str, *, other_than: int | None = None) -> None:
    found = session.scalar(select(Site.id).where(Site.name == name))
    if found is not None and found != other_than:
        raise Conflict(f"a site named {name!r} already exists")


def create_site(session: Session, data: SiteCreate, *, actor: User | None) -> Site:
    _site_name_free(session, data.name)
    site = Site(**data.model_dump())
    session.add(site)
    session.flush()
    audit.record(session, actor=actor, action="create", entity=site,
                 changes=data.model_dump(mode="json"))
    return site


def update_site(session: Session, site_id: int, data: SiteUpdate, *,
                actor: User | None) -> Site:
    """Change the fields given; audited with their before and after; stale version → 409."""
    site = get_site(session, site_id)
    changes = data.model_dump(exclude_unset=True, exclude={"version"})
    if "name" in changes and data.version == site.version:
        _site_name_free(session, changes["name"], other_than=site.id)
    audit.apply_update(session, site, changes, version=data.version, what="site", actor=actor)
    return site


def surveys_query(site_id: int):
    return (select(SiteSurvey).where(SiteSurvey.site_id == site_id)
            .order_by(SiteSurvey.measured_at.desc(), SiteSurvey.id.desc()))


def add_survey(session: Session, site_id: int, data: SiteSurveyCreate, *,
               actor: User | None) -> SiteSurvey:
    """Enter the ambient field measured at the site (history: surveys are never changed)."""
    site = get_site(session, site_id)
    survey = SiteSurvey(site_id=site.id, source=SurveySource.entered,
                        created_by_id=actor.id if actor else None, **data.model_dump())
    session.add(survey)
    session.flush()
    audit.record(session, actor=actor, action="create", entity=survey,
                 changes=data.model_dump(mode="json"))
    session.expire(site, ["surveys"])
    return survey


# --- coil systems ------------------------------------------------------------------------
def coil_systems_query(q: str | None = None):
    """Coil systems by name; ``q``: a case-insensitive part of the name or description."""
    query = (select(CoilSystem)
             .options(selectinload(CoilSystem.axes), selectinload(CoilSystem.site),
                      selectinload(CoilSystem.parameter_sets)
                      .selectinload(CoilParameterSet.approved_by))
             .order_by(CoilSystem.name))
    if q:
        query = query.where(or_(CoilSystem.name.icontains(q, autoescape=True),
                                CoilSystem.description.icontains(q, autoescape=True)))
    return query


def get_coil_system(session: Session, coil_system_id: int) -> CoilSystem:
    coil_system = session.get(CoilSystem, coil_system_id)
    if coil_system is None:
        raise NotFound(f"coil system {coil_system_id} does not exist")
    return coil_system


def _existing_site(session: Session, site_id: int | None) -> None:
    if site_id is not None and session.get(Site, site_id) is None:
        raise Invalid(f"site_id: site {site_id} does not exist")


def _geometry_json(geometry: CoilGeometry | None) -> dict[str, Any] | None:
    return None if geometry is None else geometry.model_dump(exclude_none=True)


def create_coil_system(session: Session, data: CoilSystemCreate, *, actor: User | None) -> CoilSystem:
    if session.scalar(select(CoilSystem).where(CoilSystem.name == data.name)) is not None:
        raise Conflict(f"a coil system named {data.name!r} already exists")
    _existing_site(session, data.site_id)
    coil_system = CoilSystem(
        name=data.name,
        kind=data.kind,
        description=data.description,
        geometry=_geometry_json(data.geometry),
        site_id=data.site_id,
        axes=[CoilAxis(**axis.model_dump()) for axis in data.axes],
    )
    session.add(coil_system)
    session.flush()
    audit.record(session, actor=actor, action="create", entity=coil_system,
                 changes=data.model_dump(mode="json", exclude_none=True))
    return coil_system


def update_coil_system(session: Session, coil_system_id: int, data: CoilSystemUpdate, *,
                       actor: User | None) -> CoilSystem:
    """Change the name, description, site or geometry; audited with before and after;
    stale version → 409; a geometry that does not fit the system's kind → 422."""
    coil_system = get_coil_system(session, coil_system_id)
    changes = data.model_dump(exclude_unset=True, exclude={"version", "geometry"})
    if "geometry" in data.model_fields_set:
        try:
            check_geometry(CoilSystemKind(coil_system.kind), data.geometry)
        except ValueError as exc:
            raise Invalid(f"geometry: {exc}") from None
        changes["geometry"] = _geometry_json(data.geometry)
    if data.version == coil_system.version:  # else the 409 below says why
        if "name" in changes:
            found = session.scalar(select(CoilSystem.id).where(CoilSystem.name == data.name))
            if found is not None and found != coil_system.id:
                raise Conflict(f"a coil system named {data.name!r} already exists")
        if "site_id" in changes:
            _existing_site(session, changes["site_id"])
    audit.apply_update(session, coil_system, changes, version=data.version, what="coil system",
                  actor=actor)
    if "site_id" in changes:
        session.expire(coil_system, ["site"])
    return coil_system


# --- calibrated parameter sets -----------------------------------------------------------
#: the states of a run whose result may set coil parameters
SOLVED_STATES = frozenset({RunState.solved, RunState.submitted, RunState.approved})


def parameter_sets_query(coil_system_id: int):
    """The parameter versions of a coil system, oldest first (drift over time)."""
    return (select(CoilParameterSet).where(CoilParameterSet.coil_system_id == coil_system_id)
            .options(selectinload(CoilParameterSet.approved_by))
            .order_by(CoilParameterSet.version))


def _axis_names(coil_system: CoilSystem) -> list[str]:
    return [a.name for a in coil_system.axes]


def angle_key(coil_system: CoilSystem, a: str, b: str) -> str:
    """The key of the angle between axes ``a`` and ``b``: their names in the coil system's
    order, e.g. ``XY``."""
    names = _axis_names(coil_system)
    return a + b if names.index(a) < names.index(b) else b + a


def _check_constant_key(coil_system: CoilSystem, name: str, field: str) -> None:
    if coil_system.axis(name) is None:
        raise Invalid(f"{field}: coil system {coil_system.name!r} has no axis {name!r} "
                      f"({', '.join(_axis_names(coil_system))})")


def _check_angle_key(coil_system: CoilSystem, key: str, field: str) -> None:
    names = _axis_names(coil_system)
    pairs = [(a, b) for a in names for b in names if a != b and a + b == key]
    if not pairs:
        examples = ", ".join(angle_key(coil_system, a, b)
                             for i, a in enumerate(names) for b in names[i + 1:])
        raise Invalid(f"{field}: {key!r} is not a pair of axes of coil system "
                      f"{coil_system.name!r} ({examples or 'it has one axis'})")
    a, b = pairs[0]
    if (canonical := angle_key(coil_system, a, b)) != key:
        raise Invalid(f"{field}: write the pair {key!r} as {canonical!r} (the coil system's "
                      "axis order)")


def _source_runs(session: Session, coil_system: CoilSystem, run_ids: list[int], *,
                 approver: User, field: str) -> list[Run]:
    """The runs named: each of this coil system, solved, and operated by someone other
    than the approver (four eyes); else a 422 naming the run."""
    runs = []
    for run_id in dict.fromkeys(run_ids):
        run = session.get(Run, run_id)
        if run is None:
            raise Invalid(f"{field}: run {run_id} does not exist")
        if run.coil_system_id != coil_system.id:
            raise Invalid(f"{field}: run {run_id} is of coil system {run.coil_system.name!r}, "
                          f"not {coil_system.name!r}")
        if run.state not in SOLVED_STATES:
            raise Invalid(f"{field}: run {run_id} is {run.state}; only a solved, submitted or "
                          "approved run can set calibrated parameters")
        if run.operator_id == approver.id:
            raise Invalid(f"{field}: run {run_id} was operated by {approver.email}; its results "
                          "need a second person to approve them (four eyes)")
        runs.append(run)
    return runs


def _values(values: dict[str, Any]) -> dict[str, dict[str, float]]:
    return {name: {"value": float(v["value"]),
                   "standard_uncertainty": float(v["standard_uncertainty"])}
            for name, v in values.items()}


def _new_parameter_set(session: Session, coil_system: CoilSystem, *,
                       constants: dict[str, dict[str, float]],
                       angles: dict[str, dict[str, float]], covariance: Covariance | None,
                       source_run_ids: list[int], note: str, actor: User) -> CoilParameterSet:
    """The next version: the values given over those of the version in force."""
    current = coil_system.current_parameters
    merged_constants = _values(current.constants if current else {}) | constants
    merged_angles = _values(current.angles if current else {}) | angles
    carried = sorted((set(merged_constants) - set(constants))
                     | (set(merged_angles) - set(angles)))
    if covariance is not None:
        known = ([f"S_{n}" for n in merged_constants] + [f"alpha_{k}" for k in merged_angles])
        for name in covariance.parameters:
            if name not in known:
                raise Invalid(f"covariance.parameters: {name!r} names no value of the set "
                              f"({', '.join(known) or 'it has none'}: S_<axis> for a constant, "
                              "alpha_<pair> for an angle)")
    parameter_set = CoilParameterSet(
        coil_system_id=coil_system.id, version=(current.version if current else 0) + 1,
        constants=merged_constants, angles=merged_angles,
        covariance=None if covariance is None else covariance.model_dump(),
        source_run_ids=list(dict.fromkeys(source_run_ids)), approved_by_id=actor.id,
        note=note)
    session.add(parameter_set)
    try:
        session.flush()
    except IntegrityError:  # another version was written at the same time
        session.rollback()
        raise Conflict(f"version: coil system {coil_system.id} got parameter set version "
                       f"{parameter_set.version} from someone else meanwhile; reload it and "
                       "approve again") from None
    audit.record(session, actor=actor, action="create", entity=parameter_set, changes={
        "coil_system_id": coil_system.id, "version": parameter_set.version,
        "constants": constants, "angles": angles, "covariance": parameter_set.covariance,
        "source_run_ids": parameter_set.source_run_ids, "note": note,
        "carried_forward": carried,
        "based_on_version": current.version if current else None})
    session.expire(coil_system, ["parameter_sets"])
    return parameter_set


def create_parameter_set(session: Session, coil_system_id: int, data: ParameterSetCreate, *,
                         actor: User) -> CoilParameterSet:
    """A new version of the coil system's parameters as entered (e.g. from a joint fit);
    what is not given is carried forward from the version in force."""
    coil_system = get_coil_system(session, coil_system_id)
    for name in data.constants:
        _check_constant_key(coil_system, name, f"constants.{name}")
    for key in data.angles:
        _check_angle_key(coil_system, key, f"angles.{key}")
    _source_runs(session, coil_system, data.source_run_ids, approver=actor,
                 field="source_run_ids")
    dumped = data.model_dump()
    return _new_parameter_set(
        session, coil_system, constants=_values(dumped["constants"]),
        angles=_values(dumped["angles"]), covariance=data.covariance,
        source_run_ids=data.source_run_ids, note=data.note, actor=actor)


def _run_value(run: Run, schema: type[ParameterValue], what: str) -> dict[str, float]:
    value = {"value": run.result.value, "standard_uncertainty": run.result.standard_uncertainty}
    try:
        return schema.model_validate(value).model_dump()
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(map(str, e['loc']))} {e['msg']}" for e in exc.errors())
        raise Invalid(f"run_ids: the {what} of run {run.id} cannot be used ({problems})") from None


def parameter_set_from_runs(session: Session, coil_system_id: int, data: ParameterSetFromRuns,
                            *, actor: User) -> CoilParameterSet:
    """A new version from solved runs: a coil-constant result sets its axis's constant, an
    orthogonality result its pair's angle; everything else is carried forward."""
    coil_system = get_coil_system(session, coil_system_id)
    runs = _source_runs(session, coil_system, data.run_ids, approver=actor, field="run_ids")
    constants: dict[str, dict[str, float]] = {}
    angles: dict[str, dict[str, float]] = {}
    set_by: dict[str, int] = {}
    for run in runs:
        if run.result is None:
            raise Invalid(f"run_ids: run {run.id} has no result")
        if run.procedure == Procedure.coil_constant:
            key, target = run.axes[0], constants
            target[key] = _run_value(run, ConstantValue, f"coil constant of axis {key}")
            what = f"axis {key}"
        elif run.procedure == Procedure.orthogonality:
            a, b = run.result.details.get("axes") or run.axes
            key, target = angle_key(coil_system, a, b), angles
            what = f"the angle {key}"
            target[key] = _run_value(run, AngleValue, what)
        else:
            raise Invalid(f"run_ids: run {run.id} is a {run.procedure.replace('_', ' ')} run; "
                          "only coil-constant and orthogonality results set coil parameters")
        if key in set_by:
            raise Invalid(f"run_ids: runs {set_by[key]} and {run.id} both calibrate {what}; "
                          "name one of them")
        set_by[key] = run.id
    note = data.note or "from runs " + ", ".join(str(r.id) for r in runs)
    return _new_parameter_set(session, coil_system, constants=constants, angles=angles,
                              covariance=None, source_run_ids=[r.id for r in runs], note=note,
                              actor=actor)


# --- homogeneity ------------------------------------------------------------------------
#: the tolerance of the homogeneous radius reported with a map
HOMOGENEOUS_TOLERANCE = 1e-4
#: a map may reach this many times the coil's characteristic size from the centre
MAX_MAP_REACH = 5.0
_PLANES = {MapPlane.xy: (0, 1), MapPlane.xz: (0, 2), MapPlane.yz: (1, 2)}


def science_coil_system(coil_system: CoilSystem) -> tuple[homogeneity.CoilSystem, float]:
    """The winding of one axis as the science module models it (coaxial loops on its z
    axis), and its characteristic size (radius, or half the side) in m."""
    kind = CoilSystemKind(coil_system.kind)
    geometry = coil_system.geometry
    if kind == CoilSystemKind.custom:
        raise Invalid(f"geometry: coil system {coil_system.name!r} is of kind custom: it has "
                      "no standard winding whose homogeneity can be mapped")
    if geometry is None:
        raise Invalid(f"geometry: coil system {coil_system.name!r} has no geometry; give its "
                      f"{'radius_m' if kind in CIRCULAR_KINDS else 'side_m'} to map its "
                      "homogeneity")
    constructor = getattr(homogeneity, kind.value)
    size = geometry.get("radius_m") or geometry["side_m"] / 2
    return constructor(**geometry), float(size)


@functools.lru_cache(maxsize=128)
def _homogeneous_radius_m(kind: str, geometry: tuple[tuple[str, float], ...]) -> float:
    """The homogeneous radius of a standard winding (a few tenths of a second: kept)."""
    system = getattr(homogeneity, kind)(**dict(geometry))
    return homogeneity.homogeneous_radius_m(system=system, tolerance=HOMOGENEOUS_TOLERANCE)


def homogeneity_map(coil_system: CoilSystem, *, plane: MapPlane, axis: str | None,
                    half_size_m: float | None, points: int) -> dict[str, Any]:
    """The relative deviation in ppm of one axis's field component along that axis from
    its centre value, on a points × points grid of the plane through the centre.

    The coil frame is x, y, z along the axes X, Y, Z (an axis of another name is placed
    by its orientation, see :func:`gausslab.runs.plans.axis_direction`); each axis is
    modelled as the kind's standard winding of the given size, coaxial with that axis.
    """
    system, size = science_coil_system(coil_system)
    name = axis or coil_system.axes[0].name
    mapped = coil_system.axis(name)
    if mapped is None:
        raise Invalid(f"axis: coil system {coil_system.name!r} has no axis {name!r} "
                      f"({', '.join(_axis_names(coil_system))})")
    half = 0.4 * size if half_size_m is None else half_size_m
    if half > MAX_MAP_REACH * size:
        raise Invalid(f"half_size_m: {half:g} m is more than {MAX_MAP_REACH:g} × the coil's "
                      f"size ({size:g} m)")
    direction = plans.axis_direction(mapped.name, mapped.orientation)
    k = direction[0] if direction else _axis_names(coil_system).index(mapped.name)
    first, second = _PLANES[plane]
    u = np.linspace(-half, half, points)
    frame = np.zeros((points, points, 3))  # [row (second coordinate), column (first)]
    frame[..., first] = u[None, :]
    frame[..., second] = u[:, None]
    # the science model's z is the mapped axis; its x, y the next two frame axes
    science = frame[..., [(k + 1) % 3, (k + 2) % 3, k]]
    along = homogeneity.field_nt(system=system, points_m=science)[..., 2]
    centre = homogeneity.center_field_nt_per_a(system=system)
    ppm = (along - centre) / centre * 1e6
    return {
        "plane": plane, "axis": mapped.name, "x_m": u.tolist(), "y_m": u.tolist(),
        "relative_deviation_ppm": [[float(v) if math.isfinite(v) else None for v in row]
                                   for row in ppm],
        "homogeneous_radius_m": _homogeneous_radius_m(
            coil_system.kind, tuple(sorted(coil_system.geometry.items()))),
        "homogeneous_tolerance_ppm": HOMOGENEOUS_TOLERANCE * 1e6,
    }


def instruments_query(*, q: str | None = None, kind: InstrumentKind | None = None,
                      status: InstrumentStatus | None = None,
                      calibration_state: CalibrationState | None = None,
                      today: date | None = None):
    """Instruments by kind, make and serial, filtered in SQL (so pages count right): ``q`` a
    case-insensitive part of the make, model or serial; ``calibration_state`` as of
    ``today`` (default: today, UTC)."""
    query = select(Instrument).order_by(Instrument.kind, Instrument.make, Instrument.serial,
                                        Instrument.id)
    if q and (q := q.strip()):
        query = query.where(or_(*(column.icontains(q, autoescape=True) for column in
                                  (Instrument.make, Instrument.model, Instrument.serial))))
    if kind is not None:
        query = query.where(Instrument.kind == kind)
    if status is not None:
        query = query.where(Instrument.status == status)
    if calibration_state is not None:
        query = query.where(calibration_state_condition(calibration_state,
                                                        today=today or utc_today()))
    return query


def calibration_state_condition(state: CalibrationState, *, today: date):
    """``schemas.calibration_state_of`` in SQL: the instruments in ``state`` on ``today``."""
    active = Instrument.status == InstrumentStatus.active
    due = Instrument.calibration_due
    soon = today + timedelta(days=DUE_SOON_DAYS)
    return {
        CalibrationState.not_active: Instrument.status != InstrumentStatus.active,
        CalibrationState.no_due_date: and_(active, due.is_(None)),
        CalibrationState.overdue: and_(active, due < today),
        CalibrationState.due_soon: and_(active, due >= today, due <= soon),
        CalibrationState.in_calibration: and_(active, due > soon),
    }[state]


def create_instrument(session: Session, data: InstrumentBase, *, actor: User | None) -> Instrument:
    instrument = Instrument(**data.model_dump())
    session.add(instrument)
    session.flush()
    audit.record(session, actor=actor, action="create", entity=instrument,
                 changes=data.model_dump(mode="json"))
    return instrument


def get_instrument(session: Session, instrument_id: int) -> Instrument:
    instrument = session.get(Instrument, instrument_id)
    if instrument is None:
        raise NotFound(f"instrument {instrument_id} does not exist")
    return instrument


def update_instrument(session: Session, instrument_id: int, data: InstrumentUpdate, *,
                      actor: User | None) -> Instrument:
    """Change the fields given (status, interval, connection, accuracy); audited with their
    before and after."""
    instrument = get_instrument(session, instrument_id)
    given = data.model_fields_set - {"version"}
    changes = {name: value for name, value in data.model_dump().items() if name in given}
    audit.apply_update(session, instrument, changes, version=data.version, what="instrument",
                       actor=actor)
    return instrument


def certificates_query(instrument_id: int):
    """Newest calibration first; the documents stay in the database (reading one is an
    error here: they are fetched one at a time, by certificate_file)."""
    return (select(InstrumentCertificate)
            .options(defer(InstrumentCertificate.file_content, raiseload=True))
            .where(InstrumentCertificate.instrument_id == instrument_id)
            .order_by(InstrumentCertificate.calibration_date.desc(),
                      InstrumentCertificate.id.desc()))


def add_certificate(session: Session, instrument_id: int, data: InstrumentCertificateCreate, *,
                    actor: User | None) -> InstrumentCertificate:
    """Store a calibration certificate received; the instrument is then due on its due date
    (given, or the calibration date + the instrument's interval), unless a later calibration
    is already on file."""
    instrument = get_instrument(session, instrument_id)
    if data.due_date is None and instrument.calibration_interval_days is None:
        raise Invalid(f"due_date: {instrument.label} has no calibration_interval_days; "
                      "give the certificate's due date")
    duplicate = select(InstrumentCertificate.id).where(
        InstrumentCertificate.issuer == data.issuer,
        InstrumentCertificate.certificate_number == data.certificate_number)
    if session.scalar(duplicate) is not None:
        raise Conflict(f"certificate {data.certificate_number!r} of {data.issuer!r} is already "
                       "on file")
    due = data.due_date or (data.calibration_date
                            + timedelta(days=instrument.calibration_interval_days))
    certificate = InstrumentCertificate(
        instrument_id=instrument.id, issuer=data.issuer,
        certificate_number=data.certificate_number, calibration_date=data.calibration_date,
        due_date=due, values=[value.model_dump() for value in data.values],
    )
    session.add(certificate)
    session.flush()
    audit.record(session, actor=actor, action="create", entity=certificate,
                 changes=data.model_dump(mode="json") | {"due_date": due.isoformat()})
    later = select(InstrumentCertificate.id).where(
        InstrumentCertificate.instrument_id == instrument.id,
        InstrumentCertificate.calibration_date > data.calibration_date)
    if session.scalar(later.limit(1)) is None:
        before = audit.snapshot(instrument, "calibration_due")
        instrument.calibration_due = due
        audit.record_update(session, actor=actor, action="certificate_received",
                            entity=instrument, before=before)
    session.expire(instrument, ["certificates"])
    return certificate


def calibration_problem(instrument: Instrument, *, on: date) -> str | None:
    """Why ``instrument`` may not be used in a run ``on`` that day, or None."""
    if instrument.status != InstrumentStatus.active:
        return f"{instrument.label} is {instrument.status.replace('_', ' ')}, not active"
    if instrument.calibration_due is None:
        return f"{instrument.label} has no calibration due date"
    if instrument.calibration_due < on:
        return f"{instrument.label} was due for calibration on {instrument.calibration_due}"
    return None


def instrument_runs_query(instrument_id: int):
    """The runs that used the instrument (reverse trace), newest first."""
    return (select(Run).where(Run.instruments.any(Instrument.id == instrument_id))
            .options(selectinload(Run.axis), selectinload(Run.operator),
                     selectinload(Run.result), selectinload(Run.instruments),
                     selectinload(Run.certificates_in_force))
            .order_by(Run.id.desc()))


def record_certificates_in_force(session: Session, run: Run, *,
                                 on: date) -> list[int | None]:
    """Record, for each instrument of the (flushed) ``run``, its calibration certificate in
    force ``on`` that day: the newest calibration_date on or before it (the latest entered
    of one day). A certificate entered later never changes what a run recorded.

    Returns the certificate ids in the order of ``run.instruments`` (None: none on file).
    """
    newest = (select(InstrumentCertificate.id)
              .where(InstrumentCertificate.instrument_id == run_instruments.c.instrument_id,
                     InstrumentCertificate.calibration_date <= on)
              .order_by(InstrumentCertificate.calibration_date.desc(),
                        InstrumentCertificate.id.desc())
              .limit(1).scalar_subquery())
    session.execute(update(run_instruments).where(run_instruments.c.run_id == run.id)
                    .values(certificate_id=newest))
    session.expire(run, ["certificates_in_force"])
    recorded = dict(session.execute(
        select(run_instruments.c.instrument_id, run_instruments.c.certificate_id)
        .where(run_instruments.c.run_id == run.id)).all())
    return [recorded.get(instrument.id) for instrument in run.instruments]


# --- certificate documents ---------------------------------------------------------------
#: The largest certificate document stored (a scanned PDF of a few pages fits easily)
MAX_CERTIFICATE_FILE_BYTES = 20 * 1024 * 1024
_BOMS = ((b"\xef\xbb\xbf", "utf-8"), (b"\xff\xfe", "utf-16-le"), (b"\xfe\xff", "utf-16-be"))


def get_certificate(session: Session, instrument_id: int,
                    certificate_id: int) -> InstrumentCertificate:
    """A certificate received for the instrument (its document is not loaded)."""
    instrument = get_instrument(session, instrument_id)
    certificate = session.get(InstrumentCertificate, certificate_id)
    if certificate is None or certificate.instrument_id != instrument.id:
        raise NotFound(f"certificate {certificate_id} of instrument {instrument_id} does not "
                       "exist")
    return certificate


def document_media_type(content: bytes) -> str | None:
    """``application/pdf`` (starts with ``%PDF-``), ``application/xml`` (``<`` after an
    optional byte-order mark and white space), or None for anything else."""
    if content.startswith(b"%PDF-"):
        return "application/pdf"
    head, encoding = content[:4096], "ascii"
    for bom, bom_encoding in _BOMS:
        if head.startswith(bom):
            head, encoding = head[len(bom):], bom_encoding
            break
    text = head.decode(encoding, errors="ignore").lstrip(" \t\r\n")
    return "application/xml" if text.startswith("<") else None


def safe_file_name(name: str | None, media_type: str) -> str:
    """The base name of an uploaded file without path, quotes or control characters,
    at most 255 characters; ``certificate.pdf`` / ``.xml`` when nothing is left."""
    base = re.split(r"[/\\]", name or "")[-1]
    base = re.sub(r'[\x00-\x1f\x7f"]', "", base).strip().lstrip(".")
    suffix = ".pdf" if media_type == "application/pdf" else ".xml"
    if not base:
        return f"certificate{suffix}"
    if len(base) > 255:
        _, dot, extension = base.rpartition(".")
        keep = f".{extension}" if dot and len(extension) <= 10 else ""
        base = base[:255 - len(keep)] + keep
    return base


def attach_certificate_file(session: Session, instrument_id: int, certificate_id: int, *,
                            file_name: str | None, content: bytes,
                            actor: User | None) -> InstrumentCertificate:
    """Store the certificate's document as received (PDF or XML, at most
    MAX_CERTIFICATE_FILE_BYTES) with its SHA-256; once stored it is never replaced (409)."""
    certificate = get_certificate(session, instrument_id, certificate_id)
    if certificate.file_sha256 is not None:
        raise _already_stored(certificate)
    if len(content) > MAX_CERTIFICATE_FILE_BYTES:
        raise TooLarge(f"file: the document is larger than the "
                       f"{MAX_CERTIFICATE_FILE_BYTES // (1024 * 1024)} MB "
                       f"({MAX_CERTIFICATE_FILE_BYTES} bytes) that may be stored")
    if not content:
        raise Invalid("file: the document is empty")
    media_type = document_media_type(content)
    if media_type is None:
        raise Invalid("file: not a PDF (it must start with %PDF-) or an XML document (it "
                      "must start with <); a certificate is stored as PDF or XML only")
    stored = {"file_name": safe_file_name(file_name, media_type), "file_media_type": media_type,
              "file_sha256": hashlib.sha256(content).hexdigest()}
    written = session.execute(  # the check again in the UPDATE: two uploads, one wins
        update(InstrumentCertificate.__table__)
        .where(InstrumentCertificate.id == certificate.id,
               InstrumentCertificate.file_sha256.is_(None))
        .values(**stored, file_content=content))
    if written.rowcount != 1:
        session.refresh(certificate, ["file_name", "file_sha256"])
        raise _already_stored(certificate)
    session.refresh(certificate, list(stored))
    audit.record(session, actor=actor, action="file_attached", entity=certificate,
                 changes={**stored, "size_bytes": len(content)})
    return certificate


def _already_stored(certificate: InstrumentCertificate) -> Conflict:
    return Conflict(f"file: certificate {certificate.certificate_number!r} of "
                    f"{certificate.issuer!r} already has its document "
                    f"({certificate.file_name}, SHA-256 {certificate.file_sha256}); "
                    "a certificate's document is never replaced")


def certificate_file(session: Session, instrument_id: int,
                     certificate_id: int) -> tuple[InstrumentCertificate, bytes]:
    """The certificate and its document as stored; 404 when none is stored."""
    certificate = get_certificate(session, instrument_id, certificate_id)
    content = certificate.file_content if certificate.file_sha256 is not None else None
    if content is None:
        raise NotFound(f"certificate {certificate_id} of instrument {instrument_id} has no "
                       "document stored")
    return certificate, content
