from datetime import datetime
from enum import StrEnum

from sqlalchemy import ForeignKey, String
from sqlalchemy.orm import Mapped, mapped_column, relationship

from gausslab.db import Base, UTCDateTime, utcnow


class Role(StrEnum):
    admin = "admin"
    technician = "technician"
    reviewer = "reviewer"
    signer = "signer"
    auditor = "auditor"  # read-only


class User(Base):
    __tablename__ = "users"

    id: Mapped[int] = mapped_column(primary_key=True)
    email: Mapped[str] = mapped_column(String(320), unique=True)
    password_hash: Mapped[str] = mapped_column(String(200))
    role: Mapped[Role] = mapped_column(String(20))
    is_active: Mapped[bool] = mapped_column(default=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    # An administrator's edit names the version read: a stale one is refused (409).
    version: Mapped[int] = mapped_column(default=1, server_default="1")
    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012 (SQLAlchemy reads it)

    # The API token this request authenticated with; set per request, never stored.
    api_token = None

    @property
    def acting_role(self) -> Role:
        """The role this request acts with: the API token's scope, else the user's own role.

        A token's role is at most its owner's (auth/service.py refuses a token whose owner no
        longer holds its role, and a role change revokes the tokens above the new role)."""
        return Role(self.api_token.role if self.api_token is not None else self.role)


class ApiToken(Base):
    """A long-lived bearer secret for automation; only the SHA-256 of the secret is stored."""

    __tablename__ = "api_tokens"

    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id"), index=True)
    name: Mapped[str] = mapped_column(String(100))
    role: Mapped[Role] = mapped_column(String(20))
    secret_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    expires_at: Mapped[datetime] = mapped_column(UTCDateTime())
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    last_used_at: Mapped[datetime | None] = mapped_column(UTCDateTime())

    user: Mapped[User] = relationship()
