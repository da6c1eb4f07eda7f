"""API tokens for automation, and login throttling (Redis and in-process counters)."""

import hashlib
import secrets
import time
from datetime import timedelta

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select, text

from tests.helpers import bearer, make_user

TOKENS = "/api/v1/auth/tokens"


def token_headers(secret: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {secret}"}


def mint(client, headers, **body) -> dict:
    response = client.post(TOKENS, headers=headers, json={"name": "automation", **body})
    assert response.status_code == 201, response.text
    return response.json()


def audit_events(db_session, token_id: int) -> list[tuple[str, int | None]]:
    from gausslab.audit.models import AuditEvent

    db_session.expire_all()
    rows = db_session.execute(
        select(AuditEvent.action, AuditEvent.actor_id)
        .where(AuditEvent.entity == "api_tokens", AuditEvent.entity_id == token_id)
        .order_by(AuditEvent.id)
    )
    return [tuple(row) for row in rows]


def user_id(client, headers) -> int:
    return client.get("/api/v1/auth/me", headers=headers).json()["id"]


def test_secret_is_shown_once_and_only_its_hash_is_stored(client, db_session):
    headers = bearer(client, *make_user("technician"))
    created = mint(client, headers, name="nightly export")
    secret = created["secret"]
    assert secret.startswith("glt_") and len(secret) > 40
    assert created["role"] == "technician" and created["revoked_at"] is None
    assert created["last_used_at"] is None

    row = db_session.execute(
        text("SELECT * FROM api_tokens WHERE id = :id"), {"id": created["id"]}
    ).mappings().one()
    assert row["secret_sha256"] == hashlib.sha256(secret.encode()).hexdigest()
    assert not any(secret in str(value) for value in row.values())

    listed = client.get(TOKENS, headers=headers).json()
    assert listed["total"] == 1
    [item] = listed["items"]
    assert item["id"] == created["id"] and item["name"] == "nightly export"
    assert "secret" not in item and secret not in str(listed)
    assert audit_events(db_session, created["id"]) == [("create", user_id(client, headers))]


def test_token_authenticates_as_its_owner_and_shows_last_use(client, db_session):
    from gausslab.audit.models import AuditEvent

    email, password = make_user("technician")
    headers = bearer(client, email, password)
    secret = mint(client, headers)["secret"]

    me = client.get("/api/v1/auth/me", headers=token_headers(secret))
    assert me.status_code == 200 and me.json()["email"] == email
    [item] = client.get(TOKENS, headers=headers).json()["items"]
    assert item["last_used_at"] is not None

    serial = secrets.token_hex(4)
    made = client.post("/api/v1/instruments", headers=token_headers(secret), json={
        "kind": "fluxgate", "make": "Bartington", "model": "Mag-03", "serial": serial})
    assert made.status_code == 201, made.text
    actor = db_session.scalar(select(AuditEvent.actor_id).where(
        AuditEvent.entity == "instruments", AuditEvent.entity_id == made.json()["id"]))
    assert actor == me.json()["id"]


def test_token_acts_with_its_own_role(client):
    admin = bearer(client, *make_user("admin"))
    auditor_token = token_headers(mint(client, admin, role="auditor")["secret"])
    assert client.get("/api/v1/instruments", headers=auditor_token).status_code == 200
    refused = client.post("/api/v1/instruments", headers=auditor_token, json={})
    assert refused.status_code == 403
    # …and cannot mint a broader token than the one it is
    assert client.post(TOKENS, headers=auditor_token,
                       json={"name": "x", "role": "admin"}).status_code == 403

    tech_token = token_headers(mint(client, admin, role="technician")["secret"])
    escalate = client.post(TOKENS, headers=tech_token, json={"name": "x", "role": "admin"})
    assert escalate.status_code == 403, escalate.text
    signer = client.post(TOKENS, headers=tech_token, json={"name": "x", "role": "signer"})
    assert signer.status_code == 403
    assert mint(client, tech_token)["role"] == "technician"


@pytest.mark.parametrize(("owner", "role", "allowed"), [
    ("technician", "signer", False),
    ("technician", "admin", False),
    ("technician", "reviewer", False),
    ("reviewer", "technician", False),
    ("signer", "signer", True),
    ("technician", "auditor", True),  # read-only: below every role
    ("admin", "signer", True),
    ("admin", "admin", True),
])
def test_token_role_is_at_most_the_owners(client, owner, role, allowed):
    headers = bearer(client, *make_user(owner))
    response = client.post(TOKENS, headers=headers, json={"name": "x", "role": role})
    assert response.status_code == (201 if allowed else 403), response.text
    if not allowed:
        assert set(response.json()) == {"detail"} and role in response.json()["detail"]


def test_auditor_cannot_mint_tokens(client):
    headers = bearer(client, *make_user("auditor"))
    response = client.post(TOKENS, headers=headers, json={"name": "x"})
    assert response.status_code == 403
    assert client.get(TOKENS, headers=headers).json()["total"] == 0


def test_revoked_token_is_401_and_revoke_is_audited(client, db_session):
    headers = bearer(client, *make_user("reviewer"))
    created = mint(client, headers)
    secret = created["secret"]
    assert client.get("/api/v1/auth/me", headers=token_headers(secret)).status_code == 200

    other = bearer(client, *make_user("technician"))
    stranger = client.post(f"{TOKENS}/{created['id']}/revoke", headers=other)
    assert stranger.status_code == 404  # another user's token is not even named

    revoked = client.post(f"{TOKENS}/{created['id']}/revoke", headers=headers)
    assert revoked.status_code == 200 and revoked.json()["revoked_at"] is not None
    refused = client.get("/api/v1/auth/me", headers=token_headers(secret))
    assert refused.status_code == 401
    assert refused.json() == {"detail": "invalid, expired or revoked token"}
    assert refused.headers["www-authenticate"] == "Bearer"
    again = client.post(f"{TOKENS}/{created['id']}/revoke", headers=headers)
    assert again.status_code == 409

    owner = user_id(client, headers)
    assert audit_events(db_session, created["id"]) == [("create", owner), ("revoke", owner)]
    [item] = client.get(TOKENS, headers=headers).json()["items"]
    assert item["revoked_at"] is not None


def test_admin_may_revoke_anyones_token(client, db_session):
    headers = bearer(client, *make_user("signer"))
    created = mint(client, headers)
    admin = bearer(client, *make_user("admin"))
    assert client.post(f"{TOKENS}/{created['id']}/revoke", headers=admin).status_code == 200
    assert client.get("/api/v1/auth/me",
                      headers=token_headers(created["secret"])).status_code == 401
    assert audit_events(db_session, created["id"])[-1] == ("revoke", user_id(client, admin))


def test_expired_token_is_401(client, db_session):
    headers = bearer(client, *make_user("technician"))
    created = mint(client, headers, expires_in_days=1)
    secret = created["secret"]
    assert client.get("/api/v1/auth/me", headers=token_headers(secret)).status_code == 200
    db_session.execute(text("UPDATE api_tokens SET expires_at = now() - interval '1 second' "
                            "WHERE id = :id"), {"id": created["id"]})
    db_session.commit()
    assert client.get("/api/v1/auth/me", headers=token_headers(secret)).status_code == 401


def test_token_loses_power_its_owner_lost(client, db_session):
    email, password = make_user("admin")
    created = mint(client, bearer(client, email, password), role="admin")
    db_session.execute(text("UPDATE users SET role = 'technician' WHERE email = :e"), {"e": email})
    db_session.commit()
    assert client.get("/api/v1/auth/me",
                      headers=token_headers(created["secret"])).status_code == 401


def test_unknown_or_malformed_token_is_401(client):
    for secret in ["glt_" + secrets.token_urlsafe(32), "glt_", "not-a-jwt"]:
        response = client.get("/api/v1/auth/me", headers=token_headers(secret))
        assert response.status_code == 401
        assert response.json() == {"detail": "invalid, expired or revoked token"}


@pytest.mark.parametrize("expires_in_days", [0, 367])
def test_lifetime_is_bounded(client, expires_in_days):
    headers = bearer(client, *make_user("technician"))
    response = client.post(TOKENS, headers=headers,
                           json={"name": "x", "expires_in_days": expires_in_days})
    assert response.status_code == 422 and "expires_in_days" in response.json()["detail"]


def test_default_lifetime_is_90_days(client):
    from datetime import datetime

    created = mint(client, bearer(client, *make_user("technician")))
    lifetime = (datetime.fromisoformat(created["expires_at"])
                - datetime.fromisoformat(created["created_at"]))
    assert lifetime == timedelta(days=90)


# Login throttling ----------------------------------------------------------------------------


@pytest.fixture(params=["memory", "redis"])
def limiter_factory(request, redis_broker):
    from gausslab.auth.ratelimit import MemoryLimiter, RedisLimiter

    if request.param == "memory":
        return lambda **kw: MemoryLimiter(**kw)
    return lambda **kw: RedisLimiter(redis_broker, **kw)


@pytest.fixture
def login_as(database):
    """``login_as(limiter)`` → ``login(email, password, address)`` against a fresh app."""
    from gausslab.app import create_app
    from gausslab.auth.ratelimit import get_login_limiter

    def bind(limiter=None):
        app = create_app()
        if limiter is not None:
            app.dependency_overrides[get_login_limiter] = lambda: limiter

        def login(email: str, password: str, address: str):
            with TestClient(app, client=(address, 40000)) as anywhere:
                return anywhere.post("/api/v1/auth/token",
                                     data={"username": email, "password": password})

        return login

    return bind


def address() -> str:
    return f"10.{secrets.randbelow(256)}.{secrets.randbelow(256)}.{secrets.randbelow(256)}"


def test_five_failures_for_an_email_are_429_with_retry_after(limiter_factory, login_as):
    login = login_as(limiter_factory())
    email, password = make_user("technician")
    for _ in range(5):  # from five places: the account's own counter trips
        assert login(email, "wrong-password", address()).status_code == 401
    refused = login(email, password, address())  # even the right password now
    assert refused.status_code == 429
    wait = int(refused.headers["retry-after"])
    assert 0 < wait <= 300
    assert set(refused.json()) == {"detail"}
    assert f"try again in {wait} s" in refused.json()["detail"]
    other_email, other_password = make_user("technician")
    assert login(other_email, other_password, address()).status_code == 200


def test_five_failures_from_an_address_are_429(limiter_factory, login_as):
    login = login_as(limiter_factory())
    here = address()
    for _ in range(5):  # five accounts sprayed from one address
        assert login(f"nobody-{secrets.token_hex(3)}@lab.example", "x", here).status_code == 401
    email, password = make_user("technician")
    assert login(email, password, here).status_code == 429
    assert login(email, password, address()).status_code == 200


def test_success_clears_the_accounts_counter(limiter_factory, login_as):
    login = login_as(limiter_factory())
    email, password = make_user("technician")
    for _ in range(4):
        assert login(email, "wrong-password", address()).status_code == 401
    assert login(email, password, address()).status_code == 200
    for _ in range(4):
        assert login(email, "wrong-password", address()).status_code == 401
    assert login(email, password, address()).status_code == 200


def test_block_ends_with_its_window(limiter_factory, login_as):
    login = login_as(limiter_factory(max_failures=1, window_s=1))
    email, password = make_user("technician")
    assert login(email, "wrong-password", address()).status_code == 401
    refused = login(email, password, address())
    assert refused.status_code == 429 and refused.headers["retry-after"] == "1"
    time.sleep(1.2)
    assert login(email, password, address()).status_code == 200


def test_limiter_is_redis_with_a_redis_broker_and_in_process_otherwise(monkeypatch, redis_broker,
                                                                       login_as):
    import redis

    from gausslab.auth import ratelimit
    from gausslab.settings import Settings

    def limiter_for(broker_url: str):
        monkeypatch.setattr(ratelimit, "get_settings", lambda: Settings(broker_url=broker_url))
        return ratelimit.get_login_limiter.__wrapped__()

    assert isinstance(limiter_for("redis://127.0.0.1:6379/3"), ratelimit.RedisLimiter)
    assert isinstance(limiter_for("filesystem://"), ratelimit.MemoryLimiter)  # the demo
    monkeypatch.undo()

    # The app under test (Redis broker) counts failures in Redis, shared by all processes.
    login = login_as()
    email = f"nobody-{secrets.token_hex(3)}@lab.example"
    assert login(email, "x", address()).status_code == 401
    stored = redis.Redis.from_url(redis_broker).get(f"{ratelimit.RedisLimiter.PREFIX}email:{email}")
    assert stored == b"1"
