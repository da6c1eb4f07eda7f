from datetime import UTC, datetime, timedelta
from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Query, Request, status
from fastapi.security import OAuth2PasswordRequestForm

from gausslab.auth import service
from gausslab.auth.models import Role
from gausslab.auth.ratelimit import LoginLimiter, get_login_limiter
from gausslab.auth.schemas import (
    ApiTokenCreate,
    ApiTokenCreated,
    ApiTokenRead,
    Token,
    UserCreate,
    UserRead,
    UserUpdate,
    UserUpdated,
)
from gausslab.deps import Admin, CurrentUser, SessionDep, UserReader, Writer
from gausslab.errors import ErrorBody
from gausslab.pagination import Page, Paging, paginate

router = APIRouter(prefix="/auth", tags=["auth"])
users_router = APIRouter(prefix="/users", tags=["users"])

Limiter = Annotated[LoginLimiter, Depends(get_login_limiter)]


@router.post("/token", responses={
    429: {"model": ErrorBody, "description": "Too many failed logins; see Retry-After"},
})
def login(
    request: Request,
    session: SessionDep,
    limiter: Limiter,
    form: Annotated[OAuth2PasswordRequestForm, Depends()],
) -> Token:
    email_key = f"email:{form.username.strip().lower()}"
    keys = [email_key, f"client:{request.client.host if request.client else 'unknown'}"]
    if wait := limiter.retry_after(keys):
        at = (datetime.now(UTC) + timedelta(seconds=wait)).strftime("%H:%M:%S UTC")
        raise HTTPException(
            status.HTTP_429_TOO_MANY_REQUESTS,
            detail=f"too many failed logins; try again in {wait} s (at {at})",
            headers={"Retry-After": str(wait)},
        )
    user = service.authenticate(session, form.username, form.password)
    if user is None:
        limiter.fail(keys)
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            detail="incorrect email or password",
            headers={"WWW-Authenticate": "Bearer"},
        )
    # Only the account's counter: a success must not reset the count of an address that is
    # trying many accounts.
    limiter.clear(email_key)
    return Token(access_token=service.issue_token(user))


@router.get("/me")
def me(user: CurrentUser) -> UserRead:
    return UserRead.model_validate(user)


@router.post("/tokens", status_code=status.HTTP_201_CREATED)
def create_api_token(session: SessionDep, user: Writer, data: ApiTokenCreate) -> ApiTokenCreated:
    """Mint an API token for automation; its secret is in this response only."""
    try:
        token, secret = service.create_api_token(
            session, owner=user, name=data.name, role=data.role or user.acting_role,
            lifetime=timedelta(days=data.expires_in_days),
        )
    except PermissionError as exc:
        raise HTTPException(status.HTTP_403_FORBIDDEN, detail=str(exc)) from exc
    return ApiTokenCreated(**ApiTokenRead.model_validate(token).model_dump(), secret=secret)


@router.get("/tokens")
def list_api_tokens(session: SessionDep, user: CurrentUser, paging: Paging) -> Page[ApiTokenRead]:
    """The caller's own API tokens, newest first, revoked ones included (no secrets)."""
    return paginate(session, service.api_tokens_query(user), paging, ApiTokenRead)


@router.post("/tokens/{token_id}/revoke")
def revoke_api_token(session: SessionDep, user: Writer, token_id: int) -> ApiTokenRead:
    return ApiTokenRead.model_validate(service.revoke_api_token(session, token_id, actor=user))


# --- the administration of users ---------------------------------------------------------


@users_router.get("")
def list_users(
    session: SessionDep, _: UserReader, paging: Paging,
    q: Annotated[str | None, Query(max_length=320, description="part of the email")] = None,
    role: Role | None = None,
    active: Annotated[bool | None, Query(description="true: active users only; false: "
                                         "deactivated ones only")] = None,
) -> Page[UserRead]:
    """The accounts by email (admin and auditor: the audit trail names users)."""
    return paginate(session, service.users_query(q=q, role=role, active=active), paging,
                    UserRead)


@users_router.post("", status_code=status.HTTP_201_CREATED)
def create_user(session: SessionDep, admin: Admin, data: UserCreate) -> UserRead:
    """A new active account; email taken → 409, password under the policy → 422."""
    return UserRead.model_validate(service.create_user(
        session, email=data.email, password=data.password, role=data.role, actor=admin))


@users_router.get("/{user_id}")
def get_user(session: SessionDep, _: UserReader, user_id: int) -> UserRead:
    return UserRead.model_validate(service.get_user(session, user_id))


@users_router.patch("/{user_id}")
def update_user(session: SessionDep, admin: Admin, user_id: int, data: UserUpdate) -> UserUpdated:
    """Change the role or deactivate; ``version`` is the one read (stale: 409). Deactivated:
    the user's sessions and API tokens are refused at once. A new role revokes the user's API
    tokens above it. The last active admin cannot be demoted or deactivated (422)."""
    user, revoked = service.update_user(session, user_id, data, actor=admin)
    return UserUpdated(**UserRead.model_validate(user).model_dump(),
                       revoked_api_token_ids=revoked)
