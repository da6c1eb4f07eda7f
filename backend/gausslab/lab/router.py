from fastapi import APIRouter, status

from gausslab.deps import CurrentUser, Operator, SessionDep
from gausslab.lab import service
from gausslab.lab.schemas import CoilSystemCreate, CoilSystemRead, InstrumentBase, InstrumentRead
from gausslab.pagination import Page, Paging, paginate

router = APIRouter(tags=["lab"])


@router.get("/coil-systems")
def list_coil_systems(session: SessionDep, _: CurrentUser, paging: Paging) -> Page[CoilSystemRead]:
    return paginate(session, service.coil_systems_query(), paging, CoilSystemRead)


@router.post("/coil-systems", status_code=status.HTTP_201_CREATED)
def create_coil_system(
    session: SessionDep, user: Operator, data: CoilSystemCreate
) -> CoilSystemRead:
    return CoilSystemRead.model_validate(service.create_coil_system(session, data, actor=user))


@router.get("/coil-systems/{coil_system_id}")
def get_coil_system(session: SessionDep, _: CurrentUser, coil_system_id: int) -> CoilSystemRead:
    return CoilSystemRead.model_validate(service.get_coil_system(session, coil_system_id))


@router.get("/instruments")
def list_instruments(session: SessionDep, _: CurrentUser, paging: Paging) -> Page[InstrumentRead]:
    return paginate(session, service.instruments_query(), paging, InstrumentRead)


@router.post("/instruments", status_code=status.HTTP_201_CREATED)
def create_instrument(session: SessionDep, user: Operator, data: InstrumentBase) -> InstrumentRead:
    return InstrumentRead.model_validate(service.create_instrument(session, data, actor=user))
