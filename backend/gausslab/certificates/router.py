from typing import Annotated

from fastapi import APIRouter, Depends
from fastapi.responses import Response

from gausslab.auth.models import Role, User
from gausslab.certificates import service
from gausslab.certificates.schemas import CertificateRead
from gausslab.deps import CurrentUser, SessionDep, require_roles

router = APIRouter(tags=["certificates"])
# Until review and approval exist, the technician who ran the calibration may issue.
Issuer = Annotated[User, Depends(require_roles(Role.technician, Role.signer))]


@router.post("/runs/{run_id}/certificate")
def issue_certificate(session: SessionDep, user: Issuer, run_id: int) -> CertificateRead:
    certificate = service.issue_for_run(session, run_id, issued_by=user)
    return CertificateRead.model_validate(certificate)


@router.get("/certificates/{certificate_id}")
def get_certificate(session: SessionDep, _: CurrentUser, certificate_id: int) -> CertificateRead:
    return CertificateRead.model_validate(service.get_certificate(session, certificate_id))


@router.get(
    "/certificates/{certificate_id}/pdf",
    response_class=Response,
    responses={200: {"content": {"application/pdf": {}}}},
)
def download_pdf(session: SessionDep, _: CurrentUser, certificate_id: int) -> Response:
    certificate = service.get_certificate(session, certificate_id)
    return Response(
        certificate.pdf,
        media_type="application/pdf",
        headers={
            "Content-Disposition": f'attachment; filename="{certificate.number}.pdf"',
            "X-Content-SHA256": certificate.sha256,
        },
    )
