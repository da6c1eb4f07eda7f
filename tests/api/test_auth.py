import subprocess
import sys

import jwt

from tests.helpers import bearer, make_user


def test_token_and_me(client):
    email, password = make_user("reviewer")
    headers = bearer(client, email, password)
    me = client.get("/api/v1/auth/me", headers=headers)
    assert me.status_code == 200
    assert me.json()["email"] == email and me.json()["role"] == "reviewer"


def test_wrong_password_is_401(client):
    email, _ = make_user("technician")
    response = client.post("/api/v1/auth/token", data={"username": email, "password": "nope-nope"})
    assert response.status_code == 401
    assert response.json() == {"detail": "incorrect email or password"}


def test_tampered_token_is_401(client):
    email, password = make_user("technician")
    token = bearer(client, email, password)["Authorization"].split()[1]
    forged = jwt.encode(jwt.decode(token, options={"verify_signature": False}) | {"sub": "1"},
                        "another-secret-of-at-least-32-bytes!!", algorithm="HS256")
    response = client.get("/api/v1/auth/me", headers={"Authorization": f"Bearer {forged}"})
    assert response.status_code == 401


def test_passwords_are_stored_as_argon2(db_session):
    from gausslab.auth.service import get_by_email

    email, password = make_user("auditor")
    stored = get_by_email(db_session, email).password_hash
    assert stored.startswith("$argon2id$") and password not in stored


def test_auditor_cannot_create_coil_systems(client):
    headers = bearer(client, *make_user("auditor"))
    response = client.post("/api/v1/coil-systems", headers=headers, json={
        "name": "x", "kind": "helmholtz",
        "axes": [{"name": "X", "orientation": "N-S", "approx_constant_nt_per_a": 1e4,
                  "resistance_ohm": 1, "max_current_a": 1}],
    })
    assert response.status_code == 403
    assert "technician" in response.json()["detail"]


def test_cli_user_create_reads_password_from_stdin(client, database):
    email = "cli-user@lab.example"
    done = subprocess.run(
        [sys.executable, "-m", "gausslab.cli", "user", "create", email, "--role", "signer"],
        input="correct horse battery\n", text=True, capture_output=True, check=False,
    )
    assert done.returncode == 0, done.stderr
    assert client.post(
        "/api/v1/auth/token", data={"username": email, "password": "correct horse battery"}
    ).status_code == 200
    again = subprocess.run(
        [sys.executable, "-m", "gausslab.cli", "user", "create", email, "--role", "signer"],
        input="correct horse battery\n", text=True, capture_output=True, check=False,
    )
    assert again.returncode != 0 and "already exists" in again.stderr


def test_default_secret_refused_in_production(monkeypatch):
    import pytest
    from pydantic import ValidationError

    from gausslab.settings import Settings

    monkeypatch.setenv("GAUSSLAB_MODE", "production")
    monkeypatch.delenv("GAUSSLAB_SECRET_KEY")
    with pytest.raises(ValidationError, match="GAUSSLAB_SECRET_KEY"):
        Settings()
