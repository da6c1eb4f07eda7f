from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic_core import PydanticCustomError

from gausslab.auth import policy
from gausslab.auth.models import Role


class Token(BaseModel):
    access_token: str
    token_type: str = "bearer"


class UserRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    email: str
    role: Role
    is_active: bool
    created_at: datetime
    version: int = Field(description="send it back with an edit (PATCH /users/{id})")


class UserCreate(BaseModel):
    """A new account (admin only). The email is stored trimmed and in lower case."""

    model_config = ConfigDict(extra="forbid")
    email: str = Field(examples=["ada@lab.example"])
    role: Role
    password: str = Field(
        description=f"at least {policy.MIN_PASSWORD_LENGTH} characters; stored as an argon2 "
        "hash, never shown again",
    )

    @field_validator("email")
    @classmethod
    def _email(cls, email: str) -> str:
        try:
            return policy.check_email(email)
        except ValueError as exc:
            raise PydanticCustomError("email_policy", str(exc)) from None

    @field_validator("password")
    @classmethod
    def _password(cls, password: str) -> str:
        try:
            return policy.check_password(password)
        except ValueError as exc:
            raise PydanticCustomError("password_policy", str(exc)) from None


class UserUpdate(BaseModel):
    """An administrator's edit of an account: only the fields given change. ``version`` is
    the one read: if the user changed since, the edit is refused (409), never merged."""

    model_config = ConfigDict(extra="forbid")
    version: int = Field(ge=1, description="the user's version as read")
    role: Role | None = Field(default=None, description="the new role; the user's API tokens "
                              "above it are revoked")
    is_active: bool | None = Field(default=None, description="false: the user can no longer "
                                   "log in, and their sessions and API tokens stop at once")

    @field_validator("role", "is_active")
    @classmethod
    def _not_null(cls, value, info):
        if value is None:
            raise PydanticCustomError("not_null", f"{info.field_name} cannot be null; leave it "
                                      "out to keep it as it is")
        return value


class UserUpdated(UserRead):
    revoked_api_token_ids: list[int] = Field(
        default_factory=list,
        description="the user's API tokens this edit revoked: their role is above the new role",
    )


class ApiTokenCreate(BaseModel):
    name: str = Field(min_length=1, max_length=100, description="what the token is for")
    role: Role | None = Field(
        None, description="the token's role; default the caller's. At most the caller's role: "
        "an admin may mint any role, everyone else their own role or auditor",
    )
    expires_in_days: int = Field(90, ge=1, le=366)


class ApiTokenRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str
    role: Role
    created_at: datetime
    expires_at: datetime
    revoked_at: datetime | None
    last_used_at: datetime | None


class ApiTokenCreated(ApiTokenRead):
    secret: str = Field(description="send as `Authorization: Bearer <secret>`; shown only once")
