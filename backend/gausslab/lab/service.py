from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from gausslab.audit import service as audit
from gausslab.auth.models import User
from gausslab.errors import Conflict, NotFound
from gausslab.lab.models import CoilAxis, CoilSystem, Instrument
from gausslab.lab.schemas import CoilSystemCreate, InstrumentBase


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
