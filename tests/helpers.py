"""Helpers shared by tests (no side effects: conftest.py sets up the environment)."""

import secrets
import time


def make_user(role: str) -> tuple[str, str]:
    from gausslab.auth.service import create_user
    from gausslab.db import session_scope

    email, password = f"{role}-{secrets.token_hex(4)}@lab.example", secrets.token_urlsafe(12)
    with session_scope() as session:
        create_user(session, email=email, password=password, role=role)
    return email, password


def bearer(client, email: str, password: str) -> dict[str, str]:
    response = client.post("/api/v1/auth/token", data={"username": email, "password": password})
    assert response.status_code == 200, response.text
    return {"Authorization": f"Bearer {response.json()['access_token']}"}


def wait_for(predicate, *, timeout: float, interval: float = 0.2, what: str = "condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if value := predicate():
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")
