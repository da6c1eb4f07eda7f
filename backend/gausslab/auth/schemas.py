from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from gausslab.auth.models import Role


class Token(BaseModel):
    access_token: str
    token_type: str = "bearer"


class UserRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    email: str
    role: Role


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
