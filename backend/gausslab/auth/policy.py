"""What an account's email and password must be: one policy for the API and the CLI.

Each check returns the normalised value or raises ``ValueError`` with a message that says
what is wrong (no field name: the caller adds it).
"""

import re

MIN_PASSWORD_LENGTH = 12
MAX_PASSWORD_LENGTH = 256  # argon2 takes any length; this bounds the work of one login
MAX_EMAIL_LENGTH = 320
_EMAIL = re.compile(r"[^@\s]+@[^@\s.]+(\.[^@\s.]+)+")


def normalise_email(email: str) -> str:
    """The stored form of an address: trimmed, lower case (addresses are compared so)."""
    return email.strip().lower()


def check_email(email: str) -> str:
    """``email`` normalised; ``ValueError`` unless it looks like ``name@host.domain``."""
    normalised = normalise_email(email)
    if not normalised:
        raise ValueError("is required")
    if len(normalised) > MAX_EMAIL_LENGTH:
        raise ValueError(f"has {len(normalised)} characters; at most {MAX_EMAIL_LENGTH}")
    if not _EMAIL.fullmatch(normalised):
        raise ValueError(f"{email.strip()!r} is not an email address (name@host.domain)")
    return normalised


def check_password(password: str) -> str:
    """``password`` as given; ``ValueError`` if it is shorter than :data:`MIN_PASSWORD_LENGTH`
    characters, longer than :data:`MAX_PASSWORD_LENGTH` or only spaces."""
    if len(password) < MIN_PASSWORD_LENGTH:
        raise ValueError(f"must have at least {MIN_PASSWORD_LENGTH} characters "
                         f"(this one has {len(password)})")
    if len(password) > MAX_PASSWORD_LENGTH:
        raise ValueError(f"must have at most {MAX_PASSWORD_LENGTH} characters "
                         f"(this one has {len(password)})")
    if not password.strip():
        raise ValueError("cannot be only spaces")
    return password
