"""Users, password hashes (argon2) and bearer tokens (HS256 JWT)."""

from datetime import UTC, datetime, timedelta

import jwt
from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerifyMismatchError
from sqlalchemy import select
from sqlalchemy.orm import Session

from gausslab.audit import service as audit
from gausslab.auth.models import Role, User
from gausslab.settings import get_settings

_hasher = PasswordHasher()
MIN_PASSWORD_LENGTH = 8


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def get_by_email(session: Session, email: str) -> User | None:
    return session.scalar(select(User).where(User.email == email.lower()))


def create_user(session: Session, *, email: str, password: str, role: Role) -> User:
    if len(password) < MIN_PASSWORD_LENGTH:
        raise ValueError(f"password must have at least {MIN_PASSWORD_LENGTH} characters")
    if get_by_email(session, email) is not None:
        raise ValueError(f"a user {email!r} already exists")
    user = User(email=email.lower(), password_hash=hash_password(password), role=Role(role))
    session.add(user)
    session.flush()
    audit.record(session, actor=None, action="create", entity=user,
                 changes={"email": user.email, "role": user.role})
    return user


def authenticate(session: Session, email: str, password: str) -> User | None:
    user = get_by_email(session, email)
    if user is None or not user.is_active:
        return None
    try:
        _hasher.verify(user.password_hash, password)
    except (VerifyMismatchError, InvalidHashError):
        return None
    return user


def issue_token(user: User) -> str:
    settings = get_settings()
    now = datetime.now(UTC)
    claims = {
        "sub": str(user.id),
        "role": user.role,
        "iat": now,
        "exp": now + timedelta(minutes=settings.access_token_minutes),
    }
    return jwt.encode(claims, settings.secret_key, algorithm="HS256")


def user_from_token(session: Session, token: str) -> User | None:
    try:
        claims = jwt.decode(token, get_settings().secret_key, algorithms=["HS256"])
    except jwt.PyJWTError:
        return None
    user = session.get(User, int(claims["sub"]))
    return user if user is not None and user.is_active else None
