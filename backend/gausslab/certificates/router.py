from datetime import datetime
from typing import Annotated, Literal

from fastapi import APIRouter, Body, Depends, File, Query, UploadFile
from fastapi.responses import Response

from gausslab.auth.models import Role, User
from gausslab.certificates import service, signing
from gausslab.certificates.schemas import (
    AmendmentRequest,
    CertificateRead,
    CertificateRequest,
    CertificateStatus,
    PublicKey,
    RevocationRequest,
    Verification,
    VerifiedFile,
)
from gausslab.deps import CurrentUser, SessionDep, require_roles
from gausslab.errors import Invalid
from gausslab.pagination import Page, Paging, paginate
from gausslab.runs.models import Procedure

router = APIRouter(tags=["certificates"])
public = APIRouter(prefix="/verify", tags=["verification"])
# A signer issues (after a second person approved the run), amends and revokes.
Signer = Annotated[User, Depends(require_roles(Role.signer))]
MAX_VERIFY_BYTES = 50 * 1024 * 1024

FILES = {
    "pdf": ("pdf", "application/pdf", "pdf"),
    "dcc.xml": ("dcc_xml", "application/xml", "dcc.xml"),
    "json": ("json_document", "application/json", "json"),
}


@router.post("/runs/{run_id}/certificate")
def issue_certificate(session: SessionDep, user: Signer, run_id: int,
                      data: Annotated[CertificateRequest | None, Body()] = None
                      ) -> CertificateRead:
    """Issue the certificate of an approved run: PDF, DCC XML and JSON, each hashed and
    signed. Asking again returns the certificate in force."""
    certificate = service.issue_for_run(session, run_id, issued_by=user, request=data)
    return CertificateRead.model_validate(certificate)


@router.get("/certificates")
def list_certificates(
    session: SessionDep, _: CurrentUser, paging: Paging,
    q: Annotated[str | None, Query(max_length=40, description="part of the number")] = None,
    status: CertificateStatus | None = None, procedure: Procedure | None = None,
    coil_system_id: int | None = None,
    issued_from: Annotated[datetime | None, Query(description="with a UTC offset")] = None,
    issued_to: Annotated[datetime | None, Query(description="with a UTC offset")] = None,
) -> Page[CertificateRead]:
    """Issued certificates, newest first: the auditors' portal."""
    for name, value in (("issued_from", issued_from), ("issued_to", issued_to)):
        if value is not None and value.tzinfo is None:
            raise Invalid(f"{name}: give a UTC offset (e.g. 2026-12-14T00:00:00Z)")
    query = service.certificates_query(q=q, status=status, procedure=procedure,
                                       coil_system_id=coil_system_id, issued_from=issued_from,
                                       issued_to=issued_to)
    return paginate(session, query, paging, CertificateRead)


@router.get("/certificates/{certificate_id}")
def get_certificate(session: SessionDep, _: CurrentUser, certificate_id: int) -> CertificateRead:
    return CertificateRead.model_validate(service.get_certificate(session, certificate_id))


@router.get(
    "/certificates/{certificate_id}/{rendering}",
    response_class=Response,
    responses={200: {"content": {"application/pdf": {}, "application/xml": {},
                                 "application/json": {}}}},
)
def download(session: SessionDep, _: CurrentUser, certificate_id: int,
             rendering: Literal["pdf", "dcc.xml", "json"]) -> Response:
    """One rendering exactly as issued, with its hash and signature in the headers."""
    certificate = service.get_certificate(session, certificate_id)
    column, media_type, extension = FILES[rendering]
    content, digest, signature = certificate.issued_file(column)
    if content is None:
        raise Invalid(f"certificate {certificate.number} was issued before {rendering} "
                      "renderings existed; only its PDF is on file")
    headers = {"Content-Disposition": f'attachment; filename="{certificate.number}.{extension}"',
               "X-Content-SHA256": digest}
    if signature:
        headers |= {"X-Signature-Ed25519": signature,
                    "X-Signing-Key-Id": certificate.signing_key_id or ""}
    return Response(content, media_type=media_type, headers=headers)


@router.post("/certificates/{certificate_id}/amend", status_code=201)
def amend_certificate(session: SessionDep, user: Signer, certificate_id: int,
                      data: AmendmentRequest) -> CertificateRead:
    """A new certificate replacing this one (DCC ``reportAmendedSubstituted``); the old one
    is kept, unchanged, and verifies as "amended"."""
    certificate = service.amend(session, certificate_id, issued_by=user, reason=data.reason,
                                request=data)
    return CertificateRead.model_validate(certificate)


@router.post("/certificates/{certificate_id}/revoke")
def revoke_certificate(session: SessionDep, user: Signer, certificate_id: int,
                       data: RevocationRequest) -> CertificateRead:
    certificate = service.revoke(session, certificate_id, revoked_by=user, reason=data.reason)
    return CertificateRead.model_validate(certificate)


# -- public: no login ---------------------------------------------------------------------
def _verification(session, certificate, *, message: str, uploaded: tuple[str, str] | None = None
                  ) -> Verification:
    result = certificate.result
    value, expanded = service.build_result_text(result)
    facts = service.file_facts(certificate)
    return Verification(
        found=True, number=certificate.number, status=certificate.status,
        issued_at=certificate.issued_at, item=service.item_text(result.run),
        result=f"{result.quantity}: {value} ± {expanded} (k = {result.coverage_factor:.2f})",
        replaced_by_number=certificate.replaced_by_number,
        replaces_number=certificate.replaces_number,
        revocation_reason=certificate.revocation_reason, revoked_at=certificate.revoked_at,
        uploaded_file=uploaded[0] if uploaded else None,
        uploaded_sha256=uploaded[1] if uploaded else None,
        files=[VerifiedFile(**f) for f in facts], signing_key_id=certificate.signing_key_id,
        message=message)


STATUS_TEXT = {
    "valid": "valid: issued by this laboratory and in force",
    "amended": "amended: replaced by a newer certificate, which is the one in force",
    "revoked": "revoked: withdrawn by this laboratory",
}


@public.get("/public-key")
def public_key() -> PublicKey:
    """The laboratory's Ed25519 public key that verifies every certificate's signatures."""
    key = signing.signing_key()
    return PublicKey(algorithm=signing.ALGORITHM, key_id=key.key_id,
                     pem=signing.public_key_pem(key.public))


@public.get("/{number}")
def verify_number(session: SessionDep, number: str) -> Verification:
    """What the laboratory's records say about a certificate number."""
    certificate = service.find_by_number(session, number)
    if certificate is None:
        return Verification(found=False, number=number.strip(), message=(
            f"No certificate numbered {number.strip()!r} was issued by this laboratory."))
    return _verification(session, certificate,
                         message=f"Certificate {certificate.number} is "
                                 f"{STATUS_TEXT[certificate.status]}.")


@public.post("")
def verify_file(session: SessionDep, file: Annotated[UploadFile, File(
        description="a certificate file as received: PDF, DCC XML or JSON")]) -> Verification:
    """Whether a file is, byte for byte, one this laboratory issued (by its SHA-256), and
    the certificate's status."""
    content = file.file.read(MAX_VERIFY_BYTES + 1)
    if len(content) > MAX_VERIFY_BYTES:
        raise Invalid(f"file: larger than {MAX_VERIFY_BYTES // 2**20} MB; no certificate is")
    certificate, which, digest = service.find_by_file(session, content)
    if certificate is None:
        return Verification(found=False, uploaded_sha256=digest, message=(
            "This file is not one issued by this laboratory: no certificate file has its "
            f"SHA-256 ({digest}). A file changed by even one byte does not match."))
    return _verification(session, certificate, uploaded=(which, digest), message=(
        f"This file is the {which.replace('_', ' ')} of certificate {certificate.number}, "
        f"unchanged; the certificate is {STATUS_TEXT[certificate.status]}."))
