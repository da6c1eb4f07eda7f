from fastapi import APIRouter, status

from gausslab.deps import CurrentUser, Operator, SessionDep
from gausslab.lab import service
from gausslab.lab.schemas import (
    CoilSystemCreate,
    CoilSystemRead,
    InstrumentBase,
    InstrumentCertificateCreate,
    InstrumentCertificateRead,
    InstrumentDetail,
    InstrumentRead,
    InstrumentUpdate,
)
from gausslab.pagination import Page, Paging, paginate
from gausslab.runs.schemas import RunRead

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


@router.get("/instruments/{instrument_id}")
def get_instrument(session: SessionDep, _: CurrentUser, instrument_id: int) -> InstrumentDetail:
    """The instrument with its calibration certificates received, newest first."""
    return InstrumentDetail.model_validate(service.get_instrument(session, instrument_id))


@router.patch("/instruments/{instrument_id}")
def update_instrument(
    session: SessionDep, user: Operator, instrument_id: int, data: InstrumentUpdate
) -> InstrumentRead:
    """Change the status (e.g. sent_for_calibration, out_of_service) or the calibration
    interval; only an active instrument in calibration may be used in a run."""
    return InstrumentRead.model_validate(
        service.update_instrument(session, instrument_id, data, actor=user)
    )


@router.get("/instruments/{instrument_id}/certificates")
def list_instrument_certificates(
    session: SessionDep, _: CurrentUser, instrument_id: int, paging: Paging
) -> Page[InstrumentCertificateRead]:
    service.get_instrument(session, instrument_id)
    return paginate(session, service.certificates_query(instrument_id), paging,
                    InstrumentCertificateRead)


@router.post("/instruments/{instrument_id}/certificates", status_code=status.HTTP_201_CREATED)
def add_instrument_certificate(
    session: SessionDep, user: Operator, instrument_id: int, data: InstrumentCertificateCreate
) -> InstrumentCertificateRead:
    """Enter a calibration certificate received; the instrument's calibration_due becomes the
    certificate's due date (given, or calibration_date + calibration_interval_days)."""
    return InstrumentCertificateRead.model_validate(
        service.add_certificate(session, instrument_id, data, actor=user)
    )


@router.get("/instruments/{instrument_id}/runs")
def list_instrument_runs(
    session: SessionDep, _: CurrentUser, instrument_id: int, paging: Paging
) -> Page[RunRead]:
    """The runs that used the instrument, newest first: the impact review when it is found
    out of tolerance."""
    service.get_instrument(session, instrument_id)
    return paginate(session, service.instrument_runs_query(instrument_id), paging, RunRead)
