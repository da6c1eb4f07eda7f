"""Typed dependencies: database session, current user, role guards.

A request authenticates with ``Authorization: Bearer <credential>``: a JWT from
``POST /api/v1/auth/token`` (acts with the user's role) or an API token ``glt_…`` (acts with
the token's role). Admin may do everything; auditor is read-only everywhere: every guard below
refuses it, whatever roles the guard names. The role matrix (✓ allowed, – 403, no credential 401;
tests/api/test_role_matrix.py checks every route of the app against it):

====================================================  =====  ====  ========  ======  =======
Endpoints                                             admin  tech  reviewer  signer  auditor
====================================================  =====  ====  ========  ======  =======
``GET`` everything (lists, records, live stream,        ✓      ✓      ✓        ✓       ✓
audit trail, certificates, ``/auth/me``,
``/auth/tokens``) but ``/users``
``GET /users``, ``/users/{id}`` (the accounts: the      ✓      –      –        –       ✓
audit trail names them; auditors review who
held which role)
``POST /calculate/*`` (stateless, stores nothing)       ✓      ✓      ✓        ✓       ✓
``POST /coil-systems``, ``/instruments``,               ✓      ✓      –        –       –
``/sites``, ``/sites/{id}/surveys``;
``PATCH /coil-systems/{id}``, ``/sites/{id}``
``POST /coil-systems/{id}/parameter-sets``,             ✓      –      ✓        ✓       –
``/coil-systems/{id}/parameter-sets/from-runs``
``PATCH /instruments/{id}``,                            ✓      ✓      –        –       –
``POST /instruments/{id}/certificates``,
``PUT /instruments/{id}/certificates/{id}/file``
``POST /runs``, ``/runs/import``,                       ✓      ✓      –        –       –
``/runs/{id}/abort|pause|resume``
``POST /runs/{id}/submit``, ``/runs/{id}/budget``       ✓      ✓      –        –       –
(a new budget version, before solving)
``POST /budget-templates`` (a new version)              ✓      –      ✓        ✓       –
``POST /runs/{id}/approve|return`` (not one's own)      ✓      –      ✓        ✓       –
``POST /runs/{id}/certificate``,                        ✓      –      –        ✓       –
``/certificates/{id}/amend|revoke``
``POST /comparisons``, ``/comparisons/{id}/entries``,   ✓      ✓      –        –       –
``/comparisons/{id}/import``
``POST /auth/tokens``, ``/auth/tokens/{id}/revoke``     ✓      ✓      ✓        ✓       –
``POST /users``, ``PATCH /users/{id}`` (create,         ✓      –      –        –       –
change the role, deactivate)
====================================================  =====  ====  ========  ======  =======

Public (no credential): ``GET /health``, ``POST /auth/token`` (login, throttled),
``/verify`` (certificate verification: by number, by file, the public key), ``/docs``,
``/api/v1/openapi.json`` and the built frontend.
"""

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, status
from fastapi.security import OAuth2PasswordBearer
from sqlalchemy.orm import Session

from gausslab.auth import service as auth_service
from gausslab.auth.models import Role, User
from gausslab.db import session_scope

oauth2_scheme = OAuth2PasswordBearer(
    tokenUrl="/api/v1/auth/token",
    description="A JWT from the login endpoint, or an API token `glt_…`.",
)


def get_session() -> Iterator[Session]:
    """One session per request, committed once at the request boundary."""
    with session_scope() as session:
        yield session


# scope="function": commit before the response is sent. With the default ("request") the
# commit ran after it, so a client reading right after a 201 could miss the write (or get a
# 404 for the record just created), and a failed commit still looked like a success.
SessionDep = Annotated[Session, Depends(get_session, scope="function")]


def get_current_user(session: SessionDep, token: Annotated[str, Depends(oauth2_scheme)]) -> User:
    """The user a JWT or an API token names; with an API token it acts with the token's role."""
    user = auth_service.user_from_bearer(session, token)
    if user is None:
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            detail="invalid, expired or revoked token",
            headers={"WWW-Authenticate": "Bearer"},
        )
    return user


CurrentUser = Annotated[User, Depends(get_current_user)]


def require_roles(*roles: Role):
    """Dependency that admits only the given roles: admin always, auditor never (read-only)."""
    allowed = ", ".join(r.value for r in roles if r != Role.auditor) or Role.admin.value

    def guard(user: CurrentUser) -> User:
        role = user.acting_role
        if role == Role.auditor or (role != Role.admin and role not in roles):
            raise HTTPException(status.HTTP_403_FORBIDDEN, detail=f"requires role: {allowed}")
        return user

    return guard


def allow_reading(*roles: Role):
    """Dependency for a read that not every role may make: admin always, and ``roles``
    (auditor among them if named: reading is not writing)."""
    allowed = ", ".join(dict.fromkeys([Role.admin.value, *(r.value for r in roles)]))

    def guard(user: CurrentUser) -> User:
        role = user.acting_role
        if role != Role.admin and role not in roles:
            raise HTTPException(status.HTTP_403_FORBIDDEN, detail=f"requires role: {allowed}")
        return user

    return guard


Operator = Annotated[User, Depends(require_roles(Role.technician))]
# Approval acts (a second person signs off a result): admin, reviewer, signer.
Reviewer = Annotated[User, Depends(require_roles(Role.reviewer, Role.signer))]
# Any role that may write (not auditor): for a user's own credentials.
Writer = Annotated[User, Depends(require_roles(Role.technician, Role.reviewer, Role.signer))]
# The administration of users: admin only.
Admin = Annotated[User, Depends(require_roles())]
# Reading the accounts: admin, and auditor (the audit trail names users).
UserReader = Annotated[User, Depends(allow_reading(Role.auditor))]
