from datetime import datetime

from sqlalchemy import ForeignKey, LargeBinary, String
from sqlalchemy.orm import Mapped, mapped_column, relationship

from gausslab.auth.models import User
from gausslab.db import Base, UTCDateTime, utcnow
from gausslab.runs.models import Result

#: the renderings of a certificate, by column
RENDERINGS = ("pdf", "dcc_xml", "json_document")


class Certificate(Base):
    """An issued calibration certificate; immutable once written (the database refuses any
    change once it is hashed). Its three renderings are stored with their SHA-256 and an
    Ed25519 signature each. An amendment is a new certificate naming the one it replaces;
    a revocation is a record of its own (:class:`CertificateRevocation`)."""

    __tablename__ = "certificates"

    id: Mapped[int] = mapped_column(primary_key=True)
    number: Mapped[str] = mapped_column(String(40), unique=True)
    result_id: Mapped[int] = mapped_column(ForeignKey("results.id"))
    issued_by_id: Mapped[int] = mapped_column(ForeignKey("users.id"))
    issued_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    sha256: Mapped[str] = mapped_column(String(64))  # of the PDF
    pdf: Mapped[bytes] = mapped_column(LargeBinary(), deferred=True)
    dcc_xml: Mapped[bytes | None] = mapped_column(LargeBinary(), deferred=True)
    dcc_sha256: Mapped[str | None] = mapped_column(String(64))
    json_document: Mapped[bytes | None] = mapped_column(LargeBinary(), deferred=True)
    json_sha256: Mapped[str | None] = mapped_column(String(64))
    # base64 Ed25519 signatures over each file's exact bytes, and the signing key's id
    pdf_signature: Mapped[str | None]
    dcc_signature: Mapped[str | None]
    json_signature: Mapped[str | None]
    signing_key_id: Mapped[str | None] = mapped_column(String(16))
    replaces_id: Mapped[int | None] = mapped_column(ForeignKey("certificates.id"), unique=True)
    amendment_reason: Mapped[str | None]

    result: Mapped[Result] = relationship(back_populates="certificates")
    issued_by: Mapped[User] = relationship()
    replaces: Mapped["Certificate | None"] = relationship(remote_side=[id],
                                                         foreign_keys=[replaces_id])
    replaced_by: Mapped["Certificate | None"] = relationship(
        foreign_keys=[replaces_id], viewonly=True, uselist=False,
        primaryjoin="Certificate.id == remote(Certificate.replaces_id)")
    revocation: Mapped["CertificateRevocation | None"] = relationship(viewonly=True)

    def issued_file(self, name: str) -> tuple[bytes | None, str | None, str | None]:
        """(content, SHA-256, signature) of one rendering: ``pdf``, ``dcc_xml`` or
        ``json_document`` (the PDF's hash is the column ``sha256``)."""
        digest, signature = {
            "pdf": (self.sha256, self.pdf_signature),
            "dcc_xml": (self.dcc_sha256, self.dcc_signature),
            "json_document": (self.json_sha256, self.json_signature),
        }[name]
        return getattr(self, name), digest, signature

    @property
    def issued_by_email(self) -> str:
        return self.issued_by.email

    @property
    def run_id(self) -> int:
        return self.result.run_id

    @property
    def procedure(self) -> str:
        return self.result.run.procedure

    @property
    def coil_system_name(self) -> str:
        return self.result.run.coil_system.name

    @property
    def quantity(self) -> str:
        return self.result.quantity

    @property
    def replaces_number(self) -> str | None:
        return self.replaces.number if self.replaces else None

    @property
    def replaced_by_number(self) -> str | None:
        return self.replaced_by.number if self.replaced_by else None

    @property
    def revocation_reason(self) -> str | None:
        return self.revocation.reason if self.revocation else None

    @property
    def revoked_at(self) -> datetime | None:
        return self.revocation.revoked_at if self.revocation else None

    @property
    def status(self) -> str:
        """revoked, amended (a newer certificate replaces it) or valid."""
        if self.revocation is not None:
            return "revoked"
        return "amended" if self.replaced_by is not None else "valid"


class CertificateRevocation(Base):
    """A certificate withdrawn, and why; never changed or removed."""

    __tablename__ = "certificate_revocations"

    id: Mapped[int] = mapped_column(primary_key=True)
    certificate_id: Mapped[int] = mapped_column(ForeignKey("certificates.id"), unique=True)
    reason: Mapped[str]
    revoked_by_id: Mapped[int] = mapped_column(ForeignKey("users.id"))
    revoked_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    revoked_by: Mapped[User] = relationship()
