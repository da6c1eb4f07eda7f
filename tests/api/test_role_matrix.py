"""The role matrix, endpoint by endpoint, over every route of the app.

The routes come from ``create_app()`` itself, so a new endpoint cannot escape: a new write
(anything but GET) fails ``test_every_route_is_classified`` until it is entered in ``WRITES``
with the roles it admits, and then every role is checked against it here. The matrix is
documented in the docstring of gausslab/deps.py.
"""

import re

import pytest
from fastapi.routing import iter_route_contexts

from gausslab.app import create_app
from tests.helpers import bearer, make_user

ROLES = ("admin", "technician", "reviewer", "signer", "auditor")
EVERYONE_BUT_AUDITOR = {"admin", "technician", "reviewer", "signer"}
OPERATORS = {"admin", "technician"}
REVIEWERS = {"admin", "reviewer", "signer"}  # approval acts
SIGNERS = {"admin", "signer"}  # issue, amend, revoke certificates
ADMIN = {"admin"}  # the administration of users

# No credential needed: health, login, the OpenAPI document and its viewers, the frontend.
PUBLIC = {
    ("GET", "/api/v1/health"),
    ("POST", "/api/v1/auth/token"),
    ("GET", "/api/v1/openapi.json"),
    ("GET", "/docs"),
    ("GET", "/docs/oauth2-redirect"),
    ("GET", "/redoc"),
    ("GET", "/api/v1/verify/public-key"),  # anyone may verify a certificate
    ("GET", "/api/v1/verify/{number}"),
    ("POST", "/api/v1/verify"),
    ("GET", "/{path}"),  # the built single-page app (present once the frontend is built)
}
PUBLIC_MOUNTS = {"/assets"}  # static files of the built frontend

# POSTs that store nothing: the stateless calculators, open to any authenticated user.
COMPUTE = {
    ("POST", "/api/v1/calculate/coil-constant"),
    ("POST", "/api/v1/calculate/orthogonality"),
    ("POST", "/api/v1/calculate/magnetometer"),
    ("POST", "/api/v1/calculate/homogeneity"),
}

# Every write and the roles it admits (admin always; auditor never).
WRITES = {
    ("POST", "/api/v1/auth/tokens"): EVERYONE_BUT_AUDITOR,
    ("POST", "/api/v1/auth/tokens/{token_id}/revoke"): EVERYONE_BUT_AUDITOR,
    ("POST", "/api/v1/coil-systems"): OPERATORS,
    ("PATCH", "/api/v1/coil-systems/{coil_system_id}"): OPERATORS,
    ("POST", "/api/v1/coil-systems/{coil_system_id}/parameter-sets"): REVIEWERS,
    ("POST", "/api/v1/coil-systems/{coil_system_id}/parameter-sets/from-runs"): REVIEWERS,
    ("POST", "/api/v1/sites"): OPERATORS,
    ("PATCH", "/api/v1/sites/{site_id}"): OPERATORS,
    ("POST", "/api/v1/sites/{site_id}/surveys"): OPERATORS,
    ("POST", "/api/v1/instruments"): OPERATORS,
    ("PATCH", "/api/v1/instruments/{instrument_id}"): OPERATORS,
    ("POST", "/api/v1/instruments/{instrument_id}/certificates"): OPERATORS,
    ("PUT", "/api/v1/instruments/{instrument_id}/certificates/{certificate_id}/file"): OPERATORS,
    ("POST", "/api/v1/runs"): OPERATORS,
    ("POST", "/api/v1/runs/import"): OPERATORS,
    ("POST", "/api/v1/runs/{run_id}/abort"): OPERATORS,
    ("POST", "/api/v1/runs/{run_id}/pause"): OPERATORS,
    ("POST", "/api/v1/runs/{run_id}/resume"): OPERATORS,
    ("POST", "/api/v1/runs/{run_id}/submit"): OPERATORS,
    ("POST", "/api/v1/runs/{run_id}/budget"): OPERATORS,
    ("POST", "/api/v1/budget-templates"): REVIEWERS,
    ("POST", "/api/v1/runs/{run_id}/approve"): REVIEWERS,
    ("POST", "/api/v1/runs/{run_id}/return"): REVIEWERS,
    ("POST", "/api/v1/runs/{run_id}/certificate"): SIGNERS,
    ("POST", "/api/v1/certificates/{certificate_id}/amend"): SIGNERS,
    ("POST", "/api/v1/certificates/{certificate_id}/revoke"): SIGNERS,
    ("POST", "/api/v1/comparisons"): OPERATORS,
    ("POST", "/api/v1/comparisons/{comparison_id}/entries"): OPERATORS,
    ("POST", "/api/v1/comparisons/{comparison_id}/import"): OPERATORS,
    ("POST", "/api/v1/users"): ADMIN,
    ("PATCH", "/api/v1/users/{user_id}"): ADMIN,
}

# Reads that not every role may make (every other GET: every role).
READS = {
    ("GET", "/api/v1/users"): {"admin", "auditor"},  # the audit trail names users
    ("GET", "/api/v1/users/{user_id}"): {"admin", "auditor"},
}

MISSING_ID = "2147480000"  # names no record: allowed calls end in 404/422, never a change


def app_routes() -> tuple[set[tuple[str, str]], set[str]]:
    """(method, path) of every endpoint of the app, and the paths of its mounts."""
    routes, mounts = set(), set()
    for route in iter_route_contexts(create_app().routes):
        if route.methods is None:
            mounts.add(route.path)
            continue
        routes |= {(method, route.path_format) for method in route.methods if method != "HEAD"}
    return routes, mounts


ROUTES, MOUNTS = app_routes()
GUARDED = sorted(ROUTES - PUBLIC)


def url(path: str) -> str:
    return re.sub(r"\{[^}]+\}", MISSING_ID, path)


def route_id(route: tuple[str, str]) -> str:
    return " ".join(route)


def test_every_route_is_classified():
    unclassified = {(m, p) for m, p in ROUTES - PUBLIC - COMPUTE - set(WRITES) if m != "GET"}
    assert not unclassified, f"new write endpoints: enter them in WRITES with their roles: " \
                             f"{sorted(unclassified)}"
    stale = (set(WRITES) | set(READS) | COMPUTE) - ROUTES
    assert not stale, f"entries naming no route of the app: {sorted(stale)}"
    assert MOUNTS <= PUBLIC_MOUNTS, f"new mounts: {sorted(MOUNTS - PUBLIC_MOUNTS)}"
    assert len(GUARDED) >= 30  # the enumeration itself works


@pytest.fixture(scope="module")
def credentials(client) -> dict[tuple[str, str], dict[str, str]]:
    """Headers per (role, kind): a login JWT and an API token of that role."""
    headers = {(role, "jwt"): bearer(client, *make_user(role)) for role in ROLES}
    for role in ROLES:
        minter = headers["admin", "jwt"] if role == "auditor" else headers[role, "jwt"]
        made = client.post("/api/v1/auth/tokens", headers=minter,
                           json={"name": f"matrix {role}", "role": role})
        assert made.status_code == 201, made.text
        headers[role, "api-token"] = {"Authorization": f"Bearer {made.json()['secret']}"}
    return headers


def call(client, route: tuple[str, str], headers: dict[str, str] | None = None):
    method, path = route
    return client.request(method, url(path), headers=headers or {})


@pytest.mark.parametrize("route", GUARDED, ids=route_id)
def test_no_credential_is_401_and_says_nothing_else(client, route):
    response = call(client, route)
    assert response.status_code == 401, response.text
    assert response.json() == {"detail": "Not authenticated"}
    assert response.headers["www-authenticate"] == "Bearer"
    forged = call(client, route, {"Authorization": "Bearer glt_not-a-token"})
    assert forged.status_code == 401
    assert forged.json() == {"detail": "invalid, expired or revoked token"}


@pytest.mark.parametrize("route", GUARDED, ids=route_id)
def test_each_role_gets_what_the_matrix_says(client, credentials, route):
    # reads and calculators: every role, unless READS says otherwise
    allowed = WRITES.get(route) or READS.get(route, set(ROLES))
    assert "admin" in allowed and ("auditor" not in allowed or route not in WRITES)
    for (role, kind), headers in credentials.items():
        response = call(client, route, headers)
        if role in allowed:
            assert response.status_code not in (401, 403), (role, kind, response.text)
        else:
            assert response.status_code == 403, (role, kind, response.text)
            assert set(response.json()) == {"detail"}
            assert response.json()["detail"].startswith("requires role:")


def test_public_routes_need_no_credential(client):
    for route in sorted(PUBLIC & ROUTES - {("POST", "/api/v1/auth/token"), ("GET", "/{path}"),
                                           ("POST", "/api/v1/verify")}):
        assert call(client, route).status_code == 200, route
    # without the file to verify: the server says what is missing, never asks who you are
    missing_file = call(client, ("POST", "/api/v1/verify"))
    assert missing_file.status_code == 422 and "file" in missing_file.text


def test_no_guard_admits_an_auditor():
    """Even a guard that names auditor refuses it: auditor is read-only everywhere."""
    from fastapi import HTTPException

    from gausslab.auth.models import Role, User
    from gausslab.deps import require_roles

    guard = require_roles(Role.auditor, Role.technician)
    with pytest.raises(HTTPException) as refused:
        guard(User(email="a@lab.example", role=Role.auditor))
    assert refused.value.status_code == 403
    for role in (Role.admin, Role.technician):
        assert guard(User(email="b@lab.example", role=role)).role == role
    with pytest.raises(HTTPException):
        require_roles(Role.technician)(User(email="c@lab.example", role=Role.reviewer))
