from datetime import date, timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload
from sqlalchemy.orm.exc import StaleDataError

from gausslab.audit import service as audit
from gausslab.auth.models import User
from gausslab.errors import Conflict, Invalid, NotFound
from gausslab.lab.models import CoilAxis, CoilSystem, Instrument, InstrumentCertificate
from gausslab.lab.schemas import (
    CoilSystemCreate,
    InstrumentBase,
    InstrumentCertificateCreate,
    InstrumentStatus,
    InstrumentUpdate,
)
from gausslab.runs.models import Run


def coil_systems_query():
    return select(CoilSystem).options(selectinload(CoilSystem.axes)).order_by(CoilSystem.name)


def get_coil_system(session: Session, coil_system_id: int) -> CoilSystem:
    coil_system = session.get(CoilSystem, coil_system_id)
    if coil_system is None:
        raise NotFound(f"coil system {coil_system_id} does not exist")
    return coil_system


def create_coil_system(session: Session, data: CoilSystemCreate, *, actor: User | None) -> CoilSystem:
    if session.scalar(select(CoilSystem).where(CoilSystem.name == data.name)) is not None:
        raise Conflict(f"a coil system named {data.name!r} already exists")
    coil_system = CoilSystem(
        name=data.name,
        kind=data.kind,
        description=data.description,
        axes=[CoilAxis(**axis.model_dump()) for axis in data.axes],
    )
    session.add(coil_system)
    session.flush()
    audit.record(session, actor=actor, action="create", entity=coil_system,
                 changes=data.model_dump(mode="json"))
    return coil_system


def instruments_query():
    return select(Instrument).order_by(Instrument.kind, Instrument.make, Instrument.serial)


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
    """Change the fields given (status, interval); audited with their before and after."""
    instrument = get_instrument(session, instrument_id)
    if data.version != instrument.version:
        raise _changed_since(instrument, data.version)
    changes = data.model_dump(exclude_unset=True, exclude={"version"})
    if changes:
        before = audit.snapshot(instrument, *changes)
        for name, value in changes.items():
            setattr(instrument, name, value)
        audit.record_update(session, actor=actor, entity=instrument, before=before)
        try:
            session.flush()  # UPDATE … WHERE version = the one read
        except StaleDataError:  # changed by another request between our read and write
            session.rollback()
            raise _changed_since(instrument, data.version) from None
    return instrument


def _changed_since(instrument: Instrument, version: int) -> Conflict:
    return Conflict(f"version: instrument {instrument.id} was changed by someone else since "
                    f"version {version}; reload it and apply your change again")


def certificates_query(instrument_id: int):
    return (select(InstrumentCertificate)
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
                     selectinload(Run.result), selectinload(Run.instruments))
            .order_by(Run.id.desc()))
