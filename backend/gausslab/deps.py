"""Typed dependencies: database session, current user, role guards."""

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, status
from fastapi.security import OAuth2PasswordBearer
from sqlalchemy.orm import Session

from gausslab.auth import service as auth_service
from gausslab.auth.models import Role, User
from gausslab.db import session_scope

oauth2_scheme = OAuth2PasswordBearer(tokenUrl="/api/v1/auth/token")


def get_session() -> Iterator[Session]:
    """One session per request, committed once at the request boundary."""
    with session_scope() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_session)]


def get_current_user(session: SessionDep, token: Annotated[str, Depends(oauth2_scheme)]) -> User:
    user = auth_service.user_from_token(session, token)
    if user is None:
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            detail="invalid or expired token",
            headers={"WWW-Authenticate": "Bearer"},
        )
    return user


CurrentUser = Annotated[User, Depends(get_current_user)]


def require_roles(*roles: Role):
    """Dependency that admits only the given roles (admin always)."""

    def guard(user: CurrentUser) -> User:
        if user.role != Role.admin and user.role not in roles:
            allowed = ", ".join(r.value for r in roles)
            raise HTTPException(status.HTTP_403_FORBIDDEN, detail=f"requires role: {allowed}")
        return user

    return guard


Operator = Annotated[User, Depends(require_roles(Role.technician))]
