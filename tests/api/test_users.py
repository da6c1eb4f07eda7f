"""The administration of users: accounts created by an admin with the password policy, found by
email, role and state; an edit names the version read; the lab keeps an active admin; a
deactivated user is refused at once (login, JWT, API token); a new role revokes the API tokens
above it; every write audited with before and after, never a password or its hash."""

import json
import secrets

import pytest
from sqlalchemy import select, update

from tests.helpers import bearer, make_user

USERS = "/api/v1/users"
TOKENS = "/api/v1/auth/tokens"
PASSWORD = "correct horse battery staple"


@pytest.fixture(scope="module")
def admin(client) -> dict[str, str]:
    return bearer(client, *make_user("admin"))


def new_email(prefix: str = "user") -> str:
    return f"{prefix}-{secrets.token_hex(4)}@lab.example"


def create(client, headers, **body) -> dict:
    body = {"email": new_email(), "role": "technician", "password": PASSWORD} | body
    response = client.post(USERS, headers=headers, json=body)
    assert response.status_code == 201, response.text
    return response.json()


def patch(client, headers, user: dict, **changes):
    return client.patch(f"{USERS}/{user['id']}", headers=headers,
                        json={"version": user["version"]} | changes)


def login(client, email: str, password: str = PASSWORD):
    return client.post("/api/v1/auth/token", data={"username": email, "password": password})


def logged_in(client, email: str, password: str = PASSWORD) -> dict[str, str]:
    response = login(client, email, password)
    assert response.status_code == 200, response.text
    return {"Authorization": f"Bearer {response.json()['access_token']}"}


def mint(client, headers, role: str) -> dict:
    response = client.post(TOKENS, headers=headers, json={"name": f"{role} job", "role": role})
    assert response.status_code == 201, response.text
    return response.json()


def with_secret(token: dict) -> dict[str, str]:
    return {"Authorization": f"Bearer {token['secret']}"}


def audit_of(client, headers, entity: str, entity_id: int) -> list[dict]:
    page = client.get("/api/v1/audit", headers=headers,
                      params={"entity": entity, "entity_id": entity_id})
    assert page.status_code == 200, page.text
    return page.json()["items"][::-1]  # oldest first


# --- create, list, search, paginate --------------------------------------------------------


def test_admin_creates_a_user_who_can_log_in(client, admin):
    email = new_email("Ada")
    created = create(client, admin, email=f"  {email.upper()} ", role="reviewer")
    assert created["email"] == email.lower()  # trimmed, lower case
    assert created["role"] == "reviewer" and created["is_active"] is True
    assert created["version"] == 1 and created["created_at"]
    assert set(created) == {"id", "email", "role", "is_active", "created_at", "version"}

    headers = logged_in(client, email.upper())
    me = client.get("/api/v1/auth/me", headers=headers).json()
    assert me["id"] == created["id"] and me["role"] == "reviewer"
    assert client.get(f"{USERS}/{created['id']}", headers=admin).json() == created


def test_users_are_found_by_email_role_and_state(client, admin):
    tag = secrets.token_hex(4)
    made = [create(client, admin, email=f"find-{tag}-{n}@lab.example", role=role)
            for n, role in enumerate(["technician", "signer", "technician", "auditor", "signer"])]
    patch(client, admin, made[2], is_active=False).raise_for_status()

    def emails(**params) -> list[str]:
        page = client.get(USERS, headers=admin, params={"q": tag} | params)
        assert page.status_code == 200, page.text
        return [u["email"] for u in page.json()["items"]]

    assert emails() == [u["email"] for u in made]  # by email
    assert emails(q=f"FIND-{tag}-1") == [made[1]["email"]]  # case-insensitive part
    assert emails(role="signer") == [made[1]["email"], made[4]["email"]]
    assert emails(role="technician", active="true") == [made[0]["email"]]
    assert emails(active="false") == [made[2]["email"]]
    assert client.get(USERS, headers=admin, params={"q": "%"}).json()["total"] == 0

    page = client.get(USERS, headers=admin, params={"q": tag, "limit": 2, "offset": 2}).json()
    assert page["total"] == 5 and (page["limit"], page["offset"]) == (2, 2)
    assert [u["email"] for u in page["items"]] == [made[2]["email"], made[3]["email"]]

    bad = client.get(USERS, headers=admin, params={"role": "boss"})
    assert bad.status_code == 422 and bad.json()["detail"].startswith("query.role:")


def test_users_are_read_by_admin_and_auditor_only(client, admin):
    someone = create(client, admin)
    auditor = bearer(client, *make_user("auditor"))
    assert client.get(USERS, headers=auditor).status_code == 200
    assert client.get(f"{USERS}/{someone['id']}", headers=auditor).json()["email"] == \
        someone["email"]
    for role in ("technician", "reviewer", "signer"):
        refused = client.get(USERS, headers=bearer(client, *make_user(role)))
        assert refused.status_code == 403
        assert refused.json() == {"detail": "requires role: admin, auditor"}
    # writes: admin only; an admin's auditor token may read, not write
    read_only = with_secret(mint(client, admin, "auditor"))
    assert client.get(USERS, headers=read_only).status_code == 200
    for headers in (auditor, read_only, bearer(client, *make_user("technician"))):
        assert client.post(USERS, headers=headers, json={}).status_code == 403
        assert patch(client, headers, someone, role="admin").status_code == 403
    assert client.get(f"{USERS}/2147480000", headers=admin).status_code == 404


# --- bad input ------------------------------------------------------------------------------


def test_bad_fields_are_422_naming_each_field_without_echoing_the_password(client, admin):
    secret = "tiny-pw"
    response = client.post(USERS, headers=admin,
                           json={"email": "not an address", "role": "boss", "password": secret})
    assert response.status_code == 422
    body = response.json()
    by_field = {e["loc"][-1]: e["msg"] for e in body["errors"]}
    assert by_field["password"] == "must have at least 12 characters (this one has 7)"
    assert by_field["email"].endswith("is not an email address (name@host.domain)")
    assert set(by_field) == {"email", "role", "password"}
    assert "password: must have at least 12 characters" in body["detail"]
    assert secret not in response.text

    # a missing field echoes the body: the password in it is redacted
    missing = client.post(USERS, headers=admin, json={"email": new_email(), "password": secret})
    assert missing.status_code == 422 and missing.json()["detail"].startswith("role:")
    assert secret not in missing.text

    for password, message in [(" " * 14, "cannot be only spaces"),
                              ("x" * 257, "must have at most 256 characters")]:
        refused = client.post(USERS, headers=admin, json={
            "email": new_email(), "role": "technician", "password": password})
        assert refused.status_code == 422
        assert refused.json()["detail"].startswith(f"password: {message}")

    extra = client.post(USERS, headers=admin, json={
        "email": new_email(), "role": "technician", "password": PASSWORD, "is_active": False})
    assert extra.status_code == 422 and extra.json()["detail"].startswith("is_active:")


def test_bad_edits_are_422(client, admin):
    user = create(client, admin)
    for body, field in [({"role": None}, "role"), ({"is_active": None}, "is_active"),
                        ({"role": "boss"}, "role"), ({"email": "x@lab.example"}, "email"),
                        ({"password": PASSWORD}, "password")]:
        response = patch(client, admin, user, **body)
        assert response.status_code == 422, (body, response.text)
        assert response.json()["detail"].startswith(f"{field}:"), response.text
    no_version = client.patch(f"{USERS}/{user['id']}", headers=admin, json={"role": "signer"})
    assert no_version.status_code == 422 and no_version.json()["detail"].startswith("version:")
    assert client.get(f"{USERS}/{user['id']}", headers=admin).json() == user


# --- conflicts ------------------------------------------------------------------------------


def test_an_email_taken_is_409_whatever_its_case(client, admin):
    email = new_email()
    create(client, admin, email=email)
    again = client.post(USERS, headers=admin, json={
        "email": email.upper(), "role": "signer", "password": PASSWORD})
    assert again.status_code == 409
    assert again.json() == {"detail": f"email: a user {email!r} already exists"}


def test_a_stale_version_is_409_and_changes_nothing(client, admin):
    user = create(client, admin)
    first = patch(client, admin, user, role="signer")
    assert first.status_code == 200 and first.json()["version"] == 2
    stale = patch(client, admin, user, is_active=False)  # still version 1
    assert stale.status_code == 409
    assert stale.json()["detail"].startswith(f"version: user {user['id']} was changed by "
                                             f"someone else since version 1")
    now = client.get(f"{USERS}/{user['id']}", headers=admin).json()
    assert (now["role"], now["is_active"], now["version"]) == ("signer", True, 2)
    # an edit that changes nothing keeps the version and records nothing
    same = patch(client, admin, now, role="signer")
    assert same.status_code == 200 and same.json()["version"] == 2


# --- the last active admin ------------------------------------------------------------------


@pytest.fixture
def sole_admin(client, db_session):
    """A new admin who is the only active one (the others deactivated until the test ends)."""
    from gausslab.auth.models import User

    email, password = make_user("admin")
    others = db_session.scalars(select(User.id).where(
        User.role == "admin", User.is_active.is_(True), User.email != email)).all()
    db_session.execute(update(User).where(User.id.in_(others)).values(is_active=False))
    db_session.commit()
    yield email, bearer(client, email, password)
    db_session.execute(update(User).where(User.id.in_(others)).values(is_active=True))
    db_session.commit()


def test_the_last_active_admin_cannot_be_deactivated_or_demoted(client, sole_admin):
    email, headers = sole_admin
    me = client.get("/api/v1/auth/me", headers=headers).json()
    for changes, field, what in [({"is_active": False}, "is_active", "deactivated"),
                                 ({"role": "technician"}, "role", "given another role"),
                                 ({"role": "auditor", "is_active": False}, "is_active",
                                  "deactivated")]:
        refused = patch(client, headers, me, **changes)
        assert refused.status_code == 422, refused.text
        assert refused.json() == {"detail": (
            f"{field}: {email} is the last active admin and cannot be {what}; make another "
            f"user an admin first (the lab must keep one who can manage users)")}
    assert client.get(f"{USERS}/{me['id']}", headers=headers).json()["version"] == me["version"]

    # a deactivated admin does not count; a second active one does
    other = create(client, headers, role="admin")
    patch(client, headers, other, is_active=False).raise_for_status()
    assert patch(client, headers, me, role="technician").status_code == 422
    current = client.get(f"{USERS}/{other['id']}", headers=headers).json()
    patch(client, headers, current, is_active=True).raise_for_status()
    demoted = patch(client, headers, me, role="technician")
    assert demoted.status_code == 200, demoted.text
    # …and at once acts as a technician: no more user administration
    assert client.get(USERS, headers=headers).status_code == 403


def test_two_admins_demoting_each_other_at_once_leave_one(sole_admin):
    """The active admins are locked while an edit checks them: the second edit waits for the
    first and then sees that it would leave no admin."""
    import threading

    from gausslab.auth import service
    from gausslab.auth.schemas import UserUpdate
    from gausslab.db import session_factory
    from gausslab.errors import Invalid

    first_email, _ = sole_admin
    second_email, _ = make_user("admin")
    first, second = session_factory()(), session_factory()()
    try:
        a = service.get_by_email(first, first_email)
        b = service.get_by_email(first, second_email)
        service.update_user(first, b.id, UserUpdate(version=b.version, role="technician"),
                            actor=a)  # not committed yet: holds the lock
        outcome: list[object] = []

        def demote_the_first():
            me = service.get_by_email(second, second_email)
            target = service.get_by_email(second, first_email)
            try:
                service.update_user(second, target.id, UserUpdate(version=target.version,
                                                                  role="technician"), actor=me)
                outcome.append("demoted")
            except Invalid as exc:
                outcome.append(exc)

        other = threading.Thread(target=demote_the_first)
        other.start()
        other.join(timeout=1.0)
        assert other.is_alive() and outcome == []  # waiting for the first edit's lock
        first.commit()
        other.join(timeout=10)
        [refused] = outcome
        assert isinstance(refused, Invalid)
        assert str(refused).startswith(f"role: {first_email} is the last active admin")
    finally:
        second.rollback()
        first.close()
        second.close()


# --- deactivation ---------------------------------------------------------------------------


def test_a_deactivated_user_is_refused_at_once(client, admin):
    user = create(client, admin, role="technician")
    session = logged_in(client, user["email"])
    token = mint(client, session, "technician")
    assert client.get("/api/v1/auth/me", headers=with_secret(token)).status_code == 200

    off = patch(client, admin, user, is_active=False)
    assert off.status_code == 200 and off.json()["is_active"] is False
    for headers in (session, with_secret(token)):
        refused = client.get("/api/v1/auth/me", headers=headers)
        assert refused.status_code == 401
        assert refused.json() == {"detail": "invalid, expired or revoked token"}
        assert client.get("/api/v1/coil-systems", headers=headers).status_code == 401
    again = login(client, user["email"])
    assert again.status_code == 401 and again.json() == {"detail": "incorrect email or password"}

    # a suspension lifted: the tokens were not revoked, and the user may log in again
    on = patch(client, admin, off.json(), is_active=True)
    assert on.status_code == 200
    assert client.get("/api/v1/auth/me", headers=with_secret(token)).status_code == 200
    logged_in(client, user["email"])


# --- a new role and the API tokens ----------------------------------------------------------


def test_a_new_role_revokes_the_tokens_above_it(client, admin):
    user = create(client, admin, role="admin")
    session = logged_in(client, user["email"])
    tokens = {role: mint(client, session, role)
              for role in ("admin", "technician", "reviewer", "auditor")}
    expired_id = mint(client, session, "signer")["id"]
    client.post(f"{TOKENS}/{expired_id}/revoke", headers=session).raise_for_status()

    demoted = patch(client, admin, user, role="technician")
    assert demoted.status_code == 200, demoted.text
    assert demoted.json()["role"] == "technician"
    # the admin and reviewer tokens are above a technician; the already revoked one untouched
    assert demoted.json()["revoked_api_token_ids"] == [tokens["admin"]["id"],
                                                       tokens["reviewer"]["id"]]
    for role in ("admin", "reviewer"):
        assert client.get("/api/v1/auth/me", headers=with_secret(tokens[role])).status_code == 401
    tech = with_secret(tokens["technician"])
    assert client.get("/api/v1/auth/me", headers=tech).status_code == 200
    assert client.get("/api/v1/auth/me",
                      headers=with_secret(tokens["auditor"])).status_code == 200
    listed = {t["id"]: t for t in client.get(TOKENS, headers=session).json()["items"]}
    assert {i for i, t in listed.items() if t["revoked_at"] is None} == {
        tokens["technician"]["id"], tokens["auditor"]["id"]}

    # the JWT acts with the new role on its next request
    assert client.get(USERS, headers=session).status_code == 403
    assert client.post(TOKENS, headers=session,
                       json={"name": "x", "role": "admin"}).status_code == 403

    # to another role beside technician: the technician token goes too; auditor stays
    moved = patch(client, admin, demoted.json(), role="signer")
    assert moved.json()["revoked_api_token_ids"] == [tokens["technician"]["id"]]
    assert client.get("/api/v1/auth/me", headers=tech).status_code == 401
    assert client.get("/api/v1/auth/me",
                      headers=with_secret(tokens["auditor"])).status_code == 200
    # a promotion revokes nothing
    assert patch(client, admin, moved.json(), role="admin").json()["revoked_api_token_ids"] == []


# --- the audit trail ------------------------------------------------------------------------


def test_every_write_is_audited_with_before_and_after_and_no_secret(client, admin, db_session):
    from gausslab.auth.models import User

    admin_id = client.get("/api/v1/auth/me", headers=admin).json()["id"]
    user = create(client, admin, role="technician")
    token = mint(client, logged_in(client, user["email"]), "technician")
    edited = patch(client, admin, user, role="reviewer").json()
    patch(client, admin, edited, is_active=False).raise_for_status()

    events = audit_of(client, admin, "users", user["id"])
    assert [(e["action"], e["actor_id"]) for e in events] == [
        ("create", admin_id), ("update", admin_id), ("update", admin_id)]
    assert events[0]["changes"] == {"email": user["email"], "role": "technician",
                                    "is_active": True}
    assert events[1]["changes"] == {"role": {"before": "technician", "after": "reviewer"}}
    assert events[2]["changes"] == {"is_active": {"before": True, "after": False}}

    [_, revoked] = audit_of(client, admin, "api_tokens", token["id"])
    assert revoked["action"] == "revoke" and revoked["actor_id"] == admin_id
    assert revoked["changes"]["reason"] == ("the owner's role changed from technician to "
                                            "reviewer; a technician token is above it")

    stored_hash = db_session.scalar(select(User.password_hash).where(User.id == user["id"]))
    trail = json.dumps(events) + client.get(
        "/api/v1/audit.csv", headers=admin, params={"entity": "users"}).text
    assert PASSWORD not in trail and stored_hash not in trail and "argon2" not in trail
    assert "password" not in trail


def test_the_cli_keeps_the_same_policy(db_session):
    from gausslab.auth.service import create_user
    from gausslab.errors import Conflict, Invalid

    with pytest.raises(Invalid, match=r"^password: must have at least 12 characters"):
        create_user(db_session, email=new_email(), password="short-one", role="technician")
    with pytest.raises(Invalid, match=r"^email: 'nobody' is not an email address"):
        create_user(db_session, email="nobody", password=PASSWORD, role="technician")
    email = new_email()
    create_user(db_session, email=f" {email.upper()}", password=PASSWORD, role="technician")
    with pytest.raises(Conflict, match="already exists"):
        create_user(db_session, email=email, password=PASSWORD, role="technician")
    db_session.rollback()
