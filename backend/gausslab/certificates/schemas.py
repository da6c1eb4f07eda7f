from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

CertificateStatus = Literal["valid", "amended", "revoked"]


class Customer(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    address: list[str] = Field(default_factory=list, max_length=6,
                               description="postal address lines")


class CertificateRequest(BaseModel):
    """What the certificate says beyond the run: the customer (default: the laboratory
    itself, an in-house calibration) and the item's identification."""

    customer: Customer | None = None
    item_identification: str | None = Field(default=None, min_length=1, max_length=200)
    item_manufacturer: str | None = Field(default=None, min_length=1, max_length=200)


class AmendmentRequest(CertificateRequest):
    reason: str = Field(min_length=1, max_length=2000, description="why it is amended: "
                        "stated on the new certificate")


class RevocationRequest(BaseModel):
    reason: str = Field(min_length=1, max_length=2000)


class CertificateRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    number: str
    result_id: int
    issued_at: datetime
    issued_by_email: str
    status: CertificateStatus
    sha256: str = Field(description="SHA-256 of the PDF")
    dcc_sha256: str | None
    json_sha256: str | None
    signing_key_id: str | None
    replaces_number: str | None
    replaced_by_number: str | None
    amendment_reason: str | None
    revocation_reason: str | None
    revoked_at: datetime | None
    run_id: int
    procedure: str
    coil_system_name: str
    quantity: str


class VerifiedFile(BaseModel):
    file: Literal["pdf", "dcc_xml", "json_document"]
    sha256: str
    signature: str | None = Field(description="Ed25519 over the file's bytes, base64")
    signature_valid: bool


class Verification(BaseModel):
    """What the laboratory's records say about a certificate number or a file."""

    found: bool
    number: str | None = None
    status: CertificateStatus | None = None
    issued_at: datetime | None = None
    item: str | None = None
    result: str | None = Field(default=None, description="the result as printed")
    replaced_by_number: str | None = None
    replaces_number: str | None = None
    revocation_reason: str | None = None
    revoked_at: datetime | None = None
    uploaded_sha256: str | None = Field(default=None, description="of the file uploaded")
    uploaded_file: str | None = Field(default=None, description="which of the certificate's "
                                      "files it is")
    files: list[VerifiedFile] = Field(default_factory=list)
    signing_key_id: str | None = None
    message: str


class PublicKey(BaseModel):
    algorithm: str
    key_id: str
    pem: str
