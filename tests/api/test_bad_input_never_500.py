"""Bad input gets a clear 4xx, never a 500: every route of the app, called by an admin with
ids that name no record or records of the wrong kind, malformed bodies and nonsense query
parameters, answers in the one error shape."""

import re

import pytest

from tests.api.test_role_matrix import GUARDED, route_id
from tests.helpers import bearer, make_user

BODIES = [
    None,
    {},
    [],
    "not an object",
    {"version": "seven", "rows": "none", "reason": 3, "comment": ["x"], "run_ids": "1,2",
     "constants": {"X": {"value": "big"}}, "values": [{"value": 1}], "entries": [{}]},
    {"version": 1, "coil_system_id": -1, "instrument_ids": [0, -5], "axis": "Q",
     "current_a": 1e308, "repetitions": 10**9, "procedure": "teleportation"},
]
QUERIES = [
    {"limit": "-1", "offset": "abc"},
    {"q": "x" * 5000, "status": "bogus", "kind": "bogus", "procedure": "bogus",
     "calibration_state": "bogus", "role": "bogus", "active": "maybe"},
    {"issued_from": "yesterday", "from": "2026-13-45T99:00", "to": "2026-12-14T00:00:00",
     "start": "x", "end": "y", "max_points": "0", "channel": "../../etc", "plane": "ab",
     "half_size_m": "-1", "points": "100000", "after": "-3", "entity_id": "x"},
]


@pytest.fixture(scope="module")
def admin(client):
    return bearer(client, *make_user("admin"))


def urls(path: str) -> list[str]:
    """The path with ids that name nothing, and with id 1 (often a record of another kind)."""
    return [re.sub(r"\{[^}]+\}", value, path) for value in ("2147480000", "1", "-1")]


@pytest.mark.parametrize("route", GUARDED, ids=route_id)
def test_no_route_answers_bad_input_with_a_500(client, admin, route):
    method, path = route
    if path.endswith("/live"):
        pytest.skip("a stream: covered by tests/workers/test_live_stream.py")
    for url in urls(path):
        for query in QUERIES:
            calls = ([{"json": body} for body in BODIES] if method != "GET" else [{}])
            for kwargs in calls:
                response = client.request(method, url, params=query, headers=admin, **kwargs)
                assert response.status_code < 500, (method, url, query, kwargs,
                                                    response.text[:500])
                if response.status_code >= 400:
                    assert "detail" in response.json(), response.text[:300]
