"""Users, password hashes (argon2), bearer tokens (HS256 JWT) and API tokens.

An API token (``glt_<random>``) is shown once, at creation; only its SHA-256 is stored. It acts
with its own role, which is at most its owner's: admin may mint any role, everyone else their
own role or auditor (read-only, below every role).

Administration of users (admin only): create with a role and a password (the policy in
auth/policy.py), change the role or deactivate, each audited with before and after (never the
password or its hash). What follows from an edit, at once:

- deactivated: login is refused, and the user's JWTs and API tokens are refused (401) on
  their next request: every request reads ``is_active`` (:func:`user_from_token`,
  :func:`user_from_api_token`). The tokens are not revoked: reactivating the user (a
  suspension lifted) lets unexpired ones work again; revoke them to end them for good.
- role changed: JWTs act with the new role on their next request (the role is read from the
  database, not the token's claim); the user's live API tokens whose role is above the new one
  (not :func:`role_within` it) are revoked, audited with the reason; the others keep their
  role. Authentication also refuses a token above its owner's role (a role changed outside
  the API, e.g. in the database), so a token never acts above its owner.
- the lab always keeps one active admin: an edit that would leave none is refused (422).
"""

import hashlib
import secrets
from datetime import UTC, datetime, timedelta

import jwt
from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerifyMismatchError
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from gausslab.audit import service as audit
from gausslab.auth import policy
from gausslab.auth.models import ApiToken, Role, User
from gausslab.auth.schemas import UserUpdate
from gausslab.db import utcnow
from gausslab.errors import Conflict, Invalid, NotFound
from gausslab.settings import get_settings

_hasher = PasswordHasher()
MIN_PASSWORD_LENGTH = policy.MIN_PASSWORD_LENGTH
API_TOKEN_PREFIX = "glt_"
# Refresh last_used_at at most this often: not one UPDATE per request.
LAST_USED_RESOLUTION = timedelta(minutes=1)


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def get_by_email(session: Session, email: str) -> User | None:
    return session.scalar(select(User).where(User.email == policy.normalise_email(email)))


def create_user(session: Session, *, email: str, password: str, role: Role,
                actor: User | None = None) -> User:
    """A new active user; the email normalised (trimmed, lower case) and unique.

    Raises :class:`Invalid` ("email: …", "password: …") against the policy (auth/policy.py)
    and :class:`Conflict` for an email taken (both are ``ValueError``s, as the CLI expects).
    The audit event has the email and role, never the password or its hash.
    """
    try:
        email = policy.check_email(email)
    except ValueError as exc:
        raise Invalid(f"email: {exc}") from None
    try:
        policy.check_password(password)
    except ValueError as exc:
        raise Invalid(f"password: {exc}") from None
    taken = Conflict(f"email: a user {email!r} already exists")
    if get_by_email(session, email) is not None:
        raise taken
    user = User(email=email, password_hash=hash_password(password), role=Role(role))
    try:
        with session.begin_nested():  # two requests creating the same email at once
            session.add(user)
            session.flush()
    except IntegrityError:
        raise taken from None
    audit.record(session, actor=actor, action="create", entity=user,
                 changes={"email": user.email, "role": user.role, "is_active": user.is_active})
    return user


def users_query(*, q: str | None = None, role: Role | None = None, active: bool | None = None):
    """Users by email; ``q``: a case-insensitive part of the email."""
    query = select(User).order_by(User.email)
    if q:
        query = query.where(User.email.icontains(q.strip(), autoescape=True))
    if role is not None:
        query = query.where(User.role == role)
    if active is not None:
        query = query.where(User.is_active.is_(active))
    return query


def get_user(session: Session, user_id: int) -> User:
    user = session.get(User, user_id)
    if user is None:
        raise NotFound(f"user {user_id} does not exist")
    return user


def _keep_an_active_admin(session: Session, user: User, field: str) -> None:
    """Refuse (422) an edit that would leave the lab without an active admin.

    The active admins are locked (``FOR UPDATE``) until the commit: two admins demoting each
    other at the same time cannot both succeed.
    """
    admins = session.scalars(select(User.id).where(User.role == Role.admin,
                                                   User.is_active.is_(True))
                             .with_for_update()).all()
    if not set(admins) - {user.id}:
        what = "deactivated" if field == "is_active" else "given another role"
        raise Invalid(f"{field}: {user.email} is the last active admin and cannot be {what}; "
                      f"make another user an admin first (the lab must keep one who can "
                      f"manage users)")


def _revoke_tokens_above(session: Session, user: User, *, actor: User | None,
                         before: Role) -> list[int]:
    """Revoke the user's live API tokens whose role is above the user's (new) role."""
    now = utcnow()
    live = session.scalars(select(ApiToken).where(
        ApiToken.user_id == user.id, ApiToken.revoked_at.is_(None), ApiToken.expires_at > now,
    ).order_by(ApiToken.id)).all()
    revoked = []
    for token in live:
        if role_within(token.role, user.role):
            continue
        token.revoked_at = now
        audit.record(session, actor=actor, action="revoke", entity=token, changes={
            "revoked_at": token.revoked_at.isoformat(),
            "reason": f"the owner's role changed from {before} to {user.role}; a {token.role} "
                      f"token is above it",
        })
        revoked.append(token.id)
    session.flush()
    return revoked


def update_user(session: Session, user_id: int, data: UserUpdate, *,
                actor: User | None) -> tuple[User, list[int]]:
    """Change the role or active flag given; audited with before and after.

    ``data.version`` is the one read (stale → 409). Returns the user and the ids of the API
    tokens revoked because they are above the new role.
    """
    user = get_user(session, user_id)
    audit.check_version(user, data.version, "user")
    changes = {name: value for name, value in
               data.model_dump(exclude_unset=True, exclude={"version"}).items()
               if value != getattr(user, name)}
    if not changes:
        return user, []
    stays_admin = changes.get("role", user.role) == Role.admin
    stays_active = changes.get("is_active", user.is_active)
    if user.role == Role.admin and user.is_active and not (stays_admin and stays_active):
        _keep_an_active_admin(session, user, "is_active" if not stays_active else "role")
    old_role = Role(user.role)
    audit.apply_update(session, user, changes, version=data.version, what="user", actor=actor)
    revoked = []
    if "role" in changes:
        revoked = _revoke_tokens_above(session, user, actor=actor, before=old_role)
    return user, revoked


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
