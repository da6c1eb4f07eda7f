from typing import Annotated
from urllib.parse import quote

from fastapi import APIRouter, File, Query, UploadFile, status
from fastapi.responses import Response

from gausslab.deps import CurrentUser, Operator, Reviewer, SessionDep
from gausslab.errors import ErrorBody
from gausslab.lab import service
from gausslab.lab.schemas import (
    CalibrationState,
    CoilSystemCreate,
    CoilSystemRead,
    CoilSystemUpdate,
    HomogeneityMap,
    InstrumentBase,
    InstrumentCertificateCreate,
    InstrumentCertificateRead,
    InstrumentDetail,
    InstrumentKind,
    InstrumentRead,
    InstrumentStatus,
    InstrumentUpdate,
    MapPlane,
    ParameterSetCreate,
    ParameterSetFromRuns,
    ParameterSetRead,
    SiteCreate,
    SiteDetail,
    SiteRead,
    SiteSurveyCreate,
    SiteSurveyRead,
    SiteUpdate,
)
from gausslab.pagination import Page, Paging, paginate
from gausslab.runs.schemas import RunRead

router = APIRouter(tags=["lab"])


@router.get("/sites")
def list_sites(
    session: SessionDep, _: CurrentUser, paging: Paging,
    q: Annotated[str | None, Query(max_length=200,
                                   description="part of the name or location")] = None,
) -> Page[SiteRead]:
    """Sites by name, each with its ambient field in force (the newest value of each
    surveyed quantity)."""
    return paginate(session, service.sites_query(q), paging, SiteRead)


@router.post("/sites", status_code=status.HTTP_201_CREATED)
def create_site(session: SessionDep, user: Operator, data: SiteCreate) -> SiteRead:
    return SiteRead.model_validate(service.create_site(session, data, actor=user))


@router.get("/sites/{site_id}")
def get_site(session: SessionDep, _: CurrentUser, site_id: int) -> SiteDetail:
    """The site with its ambient surveys, newest first."""
    return SiteDetail.model_validate(service.get_site(session, site_id))


@router.patch("/sites/{site_id}")
def update_site(session: SessionDep, user: Operator, site_id: int, data: SiteUpdate) -> SiteRead:
    """Change the fields given; ``version`` is the one read (stale: 409)."""
    return SiteRead.model_validate(service.update_site(session, site_id, data, actor=user))


@router.get("/sites/{site_id}/surveys")
def list_site_surveys(
    session: SessionDep, _: CurrentUser, site_id: int, paging: Paging
) -> Page[SiteSurveyRead]:
    """The ambient field surveyed at the site over time, newest first."""
    service.get_site(session, site_id)
    return paginate(session, service.surveys_query(site_id), paging, SiteSurveyRead)


@router.post("/sites/{site_id}/surveys", status_code=status.HTTP_201_CREATED)
def add_site_survey(
    session: SessionDep, user: Operator, site_id: int, data: SiteSurveyCreate
) -> SiteSurveyRead:
    """Enter the ambient field measured at the site (e.g. from an observatory); surveys are
    history and never changed. An ambient-survey run at the site adds one itself."""
    return SiteSurveyRead.model_validate(service.add_survey(session, site_id, data, actor=user))


@router.get("/coil-systems")
def list_coil_systems(
    session: SessionDep, _: CurrentUser, paging: Paging,
    q: Annotated[str | None, Query(max_length=200,
                                   description="part of the name or description")] = None,
) -> Page[CoilSystemRead]:
    return paginate(session, service.coil_systems_query(q), paging, CoilSystemRead)


@router.post("/coil-systems", status_code=status.HTTP_201_CREATED)
def create_coil_system(
    session: SessionDep, user: Operator, data: CoilSystemCreate
) -> CoilSystemRead:
    return CoilSystemRead.model_validate(service.create_coil_system(session, data, actor=user))


@router.get("/coil-systems/{coil_system_id}")
def get_coil_system(session: SessionDep, _: CurrentUser, coil_system_id: int) -> CoilSystemRead:
    return CoilSystemRead.model_validate(service.get_coil_system(session, coil_system_id))


@router.patch("/coil-systems/{coil_system_id}")
def update_coil_system(
    session: SessionDep, user: Operator, coil_system_id: int, data: CoilSystemUpdate
) -> CoilSystemRead:
    """Change the name, description, site or geometry; ``version`` is the one read (stale:
    409)."""
    return CoilSystemRead.model_validate(
        service.update_coil_system(session, coil_system_id, data, actor=user))


@router.get("/coil-systems/{coil_system_id}/parameter-sets")
def list_parameter_sets(
    session: SessionDep, _: CurrentUser, coil_system_id: int, paging: Paging
) -> Page[ParameterSetRead]:
    """The calibrated parameter versions, oldest first: the newest is in force."""
    service.get_coil_system(session, coil_system_id)
    return paginate(session, service.parameter_sets_query(coil_system_id), paging,
                    ParameterSetRead)


@router.post("/coil-systems/{coil_system_id}/parameter-sets",
             status_code=status.HTTP_201_CREATED)
def create_parameter_set(
    session: SessionDep, user: Reviewer, coil_system_id: int, data: ParameterSetCreate
) -> ParameterSetRead:
    """Approve a new version of the calibrated parameters (e.g. from a joint fit); the
    constants and angles not given are carried forward from the version in force. The
    approver may not be the operator of a source run (four eyes)."""
    return ParameterSetRead.model_validate(
        service.create_parameter_set(session, coil_system_id, data, actor=user))


@router.post("/coil-systems/{coil_system_id}/parameter-sets/from-runs",
             status_code=status.HTTP_201_CREATED)
def parameter_set_from_runs(
    session: SessionDep, user: Reviewer, coil_system_id: int, data: ParameterSetFromRuns
) -> ParameterSetRead:
    """Approve a new version from solved runs of the coil system: each coil-constant
    result sets its axis's constant, each orthogonality result its pair's angle; the rest
    is carried forward. The approver may not be the operator of a run (four eyes)."""
    return ParameterSetRead.model_validate(
        service.parameter_set_from_runs(session, coil_system_id, data, actor=user))


@router.get("/coil-systems/{coil_system_id}/homogeneity-map")
def get_homogeneity_map(
    session: SessionDep, _: CurrentUser, coil_system_id: int,
    plane: MapPlane = MapPlane.xy,
    half_size_m: Annotated[float | None, Query(
        gt=0, allow_inf_nan=False,
        description="half the side of the mapped square, m (default: 0.4 × the radius or "
        "half the side)")] = None,
    points: Annotated[int, Query(ge=3, le=101, description="grid points per side")] = 41,
    axis: Annotated[str | None, Query(max_length=10, description="the coil axis mapped "
                                      "(default: the first)")] = None,
) -> HomogeneityMap:
    """The relative deviation (ppm) of the axis's field component along it from its value
    at the centre, in a plane through the centre (x, y, z along the axes X, Y, Z), from the
    kind's standard winding at the system's geometry; 422 without a geometry."""
    coil_system = service.get_coil_system(session, coil_system_id)
    return HomogeneityMap.model_validate(service.homogeneity_map(
        coil_system, plane=plane, axis=axis, half_size_m=half_size_m, points=points))


@router.get("/instruments")
def list_instruments(
    session: SessionDep, _: CurrentUser, paging: Paging,
    q: Annotated[str | None, Query(max_length=100,
                                   description="part of the make, model or serial")] = None,
    kind: InstrumentKind | None = None,
    status_: Annotated[InstrumentStatus | None, Query(alias="status")] = None,
    calibration_state: Annotated[CalibrationState | None, Query(
        description="as of today (UTC); due_soon: due within 30 days")] = None,
) -> Page[InstrumentRead]:
    query = service.instruments_query(q=q, kind=kind, status=status_,
                                      calibration_state=calibration_state)
    return paginate(session, query, paging, InstrumentRead)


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
    """Change the status (e.g. sent_for_calibration, out_of_service), the calibration
    interval, the connection or the accuracy specification (null clears the last two); only
    an active instrument in calibration may be used in a run."""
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


@router.put(
    "/instruments/{instrument_id}/certificates/{certificate_id}/file",
    responses={413: {"model": ErrorBody, "description": "Larger than 20 MB"}},
)
def attach_certificate_file(
    session: SessionDep, user: Operator, instrument_id: int, certificate_id: int,
    file: Annotated[UploadFile, File(description="the certificate as received: PDF or XML, "
                                                 "at most 20 MB")],
) -> InstrumentCertificateRead:
    """Store the certificate document received, with its SHA-256. It is stored once: a
    second upload is a 409 (a corrected certificate is a new certificate)."""
    content = file.file.read(service.MAX_CERTIFICATE_FILE_BYTES + 1)  # more is refused
    return InstrumentCertificateRead.model_validate(service.attach_certificate_file(
        session, instrument_id, certificate_id, file_name=file.filename, content=content,
        actor=user))


@router.get(
    "/instruments/{instrument_id}/certificates/{certificate_id}/file",
    response_class=Response,
    responses={200: {"content": {"application/pdf": {}, "application/xml": {}},
                     "description": "The document as stored"}},
)
def download_certificate_file(
    session: SessionDep, _: CurrentUser, instrument_id: int, certificate_id: int
) -> Response:
    """The certificate document as received (attachment), with its SHA-256 in
    X-Content-SHA256; 404 when none is stored."""
    certificate, content = service.certificate_file(session, instrument_id, certificate_id)
    return Response(content, media_type=certificate.file_media_type, headers={
        "Content-Disposition": attachment(certificate.file_name),
        "X-Content-SHA256": certificate.file_sha256,
    })


def attachment(file_name: str) -> str:
    """Content-Disposition for ``file_name``: an ASCII fallback and the UTF-8 name."""
    fallback = file_name.encode("ascii", "replace").decode().replace("?", "_")
    return f'attachment; filename="{fallback}"; filename*=UTF-8\'\'{quote(file_name)}'


@router.get("/instruments/{instrument_id}/runs")
def list_instrument_runs(
    session: SessionDep, _: CurrentUser, instrument_id: int, paging: Paging
) -> Page[RunRead]:
    """The runs that used the instrument, newest first: the impact review when it is found
    out of tolerance."""
    service.get_instrument(session, instrument_id)
    return paginate(session, service.instrument_runs_query(instrument_id), paging, RunRead)
