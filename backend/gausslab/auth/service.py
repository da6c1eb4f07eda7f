"""Users, password hashes (argon2), bearer tokens (HS256 JWT) and API tokens.

An API token (``glt_<random>``) is shown once, at creation; only its SHA-256 is stored. It acts
with its own role, which is at most its owner's: admin may mint any role, everyone else their
own role or auditor (read-only, below every role).
"""

import hashlib
import secrets
from datetime import UTC, datetime, timedelta

import jwt
from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerifyMismatchError
from sqlalchemy import select
from sqlalchemy.orm import Session

from gausslab.audit import service as audit
from gausslab.auth.models import ApiToken, Role, User
from gausslab.db import utcnow
from gausslab.errors import Conflict, NotFound
from gausslab.settings import get_settings

_hasher = PasswordHasher()
MIN_PASSWORD_LENGTH = 8
API_TOKEN_PREFIX = "glt_"
# Refresh last_used_at at most this often: not one UPDATE per request.
LAST_USED_RESOLUTION = timedelta(minutes=1)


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


def role_within(role: Role, limit: Role) -> bool:
    """Whether ``role`` grants no more than ``limit``: admin > every role > auditor."""
    return limit == Role.admin or role in (limit, Role.auditor)


def _digest(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def create_api_token(
    session: Session, *, owner: User, name: str, role: Role, lifetime: timedelta
) -> tuple[ApiToken, str]:
    """Mint a token for ``owner``; returns it and its secret, which is not stored."""
    if not role_within(role, owner.acting_role):
        raise PermissionError(f"a {owner.acting_role} cannot mint a {role} token")
    secret = API_TOKEN_PREFIX + secrets.token_urlsafe(32)
    now = utcnow()
    token = ApiToken(user_id=owner.id, name=name, role=Role(role), secret_sha256=_digest(secret),
                     created_at=now, expires_at=now + lifetime)
    session.add(token)
    session.flush()
    audit.record(session, actor=owner, action="create", entity=token,
                 changes={"name": name, "role": token.role, "owner_id": owner.id,
                          "expires_at": token.expires_at.isoformat()})
    return token, secret


def api_tokens_query(owner: User):
    return select(ApiToken).where(ApiToken.user_id == owner.id).order_by(ApiToken.id.desc())


def revoke_api_token(session: Session, token_id: int, *, actor: User) -> ApiToken:
    """Revoke a token of ``actor`` (an admin may revoke anyone's)."""
    token = session.get(ApiToken, token_id)
    if token is None or (token.user_id != actor.id and actor.acting_role != Role.admin):
        raise NotFound(f"API token {token_id} does not exist")
    if token.revoked_at is not None:
        raise Conflict(f"API token {token_id} was already revoked at {token.revoked_at}")
    token.revoked_at = utcnow()
    session.flush()
    audit.record(session, actor=actor, action="revoke", entity=token,
                 changes={"revoked_at": token.revoked_at.isoformat()})
    return token


def user_from_api_token(session: Session, secret: str) -> User | None:
    """The active owner of a live token, acting with the token's role; None if refused."""
    token = session.scalar(select(ApiToken).where(ApiToken.secret_sha256 == _digest(secret)))
    now = utcnow()
    if token is None or token.revoked_at is not None or token.expires_at <= now:
        return None
    user = token.user
    if not user.is_active or not role_within(token.role, user.role):
        return None  # the owner lost the role the token was minted with
    if token.last_used_at is None or now - token.last_used_at >= LAST_USED_RESOLUTION:
        token.last_used_at = now
    user.api_token = token
    return user


def user_from_bearer(session: Session, bearer: str) -> User | None:
    """The user a bearer credential (API token or JWT) names; None if it is not valid."""
    if bearer.startswith(API_TOKEN_PREFIX):
        return user_from_api_token(session, bearer)
    return user_from_token(session, bearer)
