import csv
import io
import json
import secrets
from datetime import datetime, timedelta, timezone

import pytest
from sqlalchemy import select, text
from sqlalchemy.exc import DBAPIError

from tests.api.test_lab import coil_system_body
from tests.helpers import bearer, make_user


def test_writes_are_audited(client, auth_headers):
    me = client.get("/api/v1/auth/me", headers=auth_headers).json()
    created = client.post("/api/v1/coil-systems", json=coil_system_body(),
                          headers=auth_headers).json()
    events = client.get("/api/v1/audit", params={"entity": "coil_systems",
                                                 "entity_id": created["id"]},
                        headers=auth_headers).json()["items"]
    assert len(events) == 1
    assert events[0]["action"] == "create" and events[0]["actor_id"] == me["id"]
    assert events[0]["actor_email"] == me["email"]
    assert events[0]["changes"]["name"] == created["name"]


def draft_run_with_a_sample(session) -> int:
    from gausslab.auth.models import User
    from gausslab.db import utcnow
    from gausslab.lab.models import CoilAxis, CoilSystem
    from gausslab.runs.models import Run, Sample

    system = CoilSystem(name=f"immutability {utcnow().timestamp()}", kind="helmholtz", axes=[
        CoilAxis(name="X", orientation="N-S", approx_constant_nt_per_a=1e4, resistance_ohm=1,
                 max_current_a=1)])
    run = Run(procedure="coil_constant", coil_system=system, axis=system.axes[0],
              operator=session.query(User).first(), station="none", parameters={})
    session.add(Sample(run=run, time=utcnow(), channel="field_nt", value=48_000.0))
    session.commit()
    return run.id


@pytest.mark.parametrize("table", ["audit_events", "samples", "run_events"])
def test_append_only_tables_refuse_update_delete_and_truncate(db_session, client, auth_headers,
                                                              table):
    client.post("/api/v1/coil-systems", json=coil_system_body(), headers=auth_headers)
    run_id = draft_run_with_a_sample(db_session)
    db_session.execute(text("INSERT INTO run_events (run_id, time, kind, message) "
                            "VALUES (:r, now(), 'paused', 'test')"), {"r": run_id})
    db_session.commit()
    for statement in (f"UPDATE {table} SET id = id", f"DELETE FROM {table}",
                      f"TRUNCATE {table} CASCADE"):
        with pytest.raises(DBAPIError, match="immutable"):
            db_session.execute(text(statement))
        db_session.rollback()


# --- before and after --------------------------------------------------------------------


def events_of(client, headers, **filters) -> list[dict]:
    response = client.get("/api/v1/audit", params={"limit": 500, **filters}, headers=headers)
    assert response.status_code == 200, response.text
    return response.json()["items"]


def test_an_update_stores_only_the_changed_fields_before_and_after(db_session):
    from gausslab.audit import service as audit
    from gausslab.lab.models import CoilSystem

    system = CoilSystem(name=f"update {secrets.token_hex(3)}", kind="helmholtz",
                        description="before")
    db_session.add(system)
    db_session.flush()
    before = audit.snapshot(system)
    assert set(before) >= {"id", "name", "kind", "description", "created_at"}
    assert before["created_at"].endswith("Z")
    system.description, system.kind = "after", "braunbek"
    event = audit.record_update(db_session, actor=None, entity=system, before=before)
    assert (event.action, event.entity, event.entity_id) == ("update", "coil_systems", system.id)
    assert event.changes == {"description": {"before": "before", "after": "after"},
                             "kind": {"before": "helmholtz", "after": "braunbek"}}
    # nothing changed: nothing recorded
    assert audit.record_update(db_session, actor=None, entity=system,
                               before=audit.snapshot(system)) is None
    db_session.rollback()


def test_before_and_after_are_json_with_utc_times():
    from gausslab.audit import service as audit

    plus_one = timezone(timedelta(hours=1))
    assert audit.diff(
        {"at": datetime(2026, 12, 13, 11, 0, 0, 250_000, tzinfo=plus_one), "n": 1, "gone": "x"},
        {"at": None, "n": 1.0, "new": [1, 2]},
    ) == {
        "at": {"before": "2026-12-13T10:00:00.250000Z", "after": None},
        "gone": {"before": "x", "after": None},
        "new": {"before": None, "after": [1, 2]},
    }


def test_a_run_state_transition_is_recorded_before_and_after(db_session, client, auth_headers):
    me = client.get("/api/v1/auth/me", headers=auth_headers).json()
    run_id = draft_run_with_a_sample(db_session)
    response = client.post(f"/api/v1/runs/{run_id}/abort", headers=auth_headers)
    assert response.status_code == 200, response.text
    [event] = events_of(client, auth_headers, entity="runs", entity_id=run_id, action="state")
    assert event["actor_id"] == me["id"] and event["actor_email"] == me["email"]
    assert event["changes"] == {
        "state": {"before": "draft", "after": "aborted"},
        "error": {"before": None, "after": "aborted before it started"},
    }


def test_pause_and_resume_record_the_request_before_and_after(db_session, client, auth_headers):
    from gausslab.runs.models import Run, RunState

    run = db_session.get(Run, draft_run_with_a_sample(db_session))
    run.state = RunState.running  # as the station worker leaves it (not an API write)
    db_session.commit()
    paused = client.post(f"/api/v1/runs/{run.id}/pause", headers=auth_headers)
    assert paused.status_code == 200, paused.text
    resumed = client.post(f"/api/v1/runs/{run.id}/resume", headers=auth_headers)
    assert resumed.status_code == 200, resumed.text

    resume, pause = events_of(client, auth_headers, entity="runs", entity_id=run.id)
    requested = pause["changes"]["pause_requested_at"]
    assert pause["action"] == "pause_requested" and requested["before"] is None
    assert requested["after"].endswith("Z")
    assert (datetime.fromisoformat(requested["after"])
            == datetime.fromisoformat(paused.json()["pause_requested_at"]))
    assert resume["action"] == "resume_requested"
    assert resume["changes"] == {"pause_requested_at": {"before": requested["after"],
                                                        "after": None}}


# --- filters for auditors ----------------------------------------------------------------


@pytest.fixture
def someone(client):
    """A new technician with two coil systems created through the API."""
    email, password = make_user("technician")
    headers = bearer(client, email, password)
    me = client.get("/api/v1/auth/me", headers=headers).json()
    systems = [client.post("/api/v1/coil-systems", json=coil_system_body(description=text),
                           headers=headers).json()
               for text in ("plain", 'a "quoted", comma\nand a second line; µT')]
    return {"email": email, "id": me["id"], "headers": headers, "systems": systems}


def test_events_are_filtered_by_actor_email_or_id(client, auth_headers, someone):
    ids = [s["id"] for s in someone["systems"]]
    for actor in (someone["email"], someone["email"].upper(), str(someone["id"])):
        events = events_of(client, auth_headers, actor=actor)
        assert [(e["entity"], e["entity_id"], e["action"]) for e in events] == [
            ("coil_systems", ids[1], "create"), ("coil_systems", ids[0], "create")], actor
        assert {e["actor_email"] for e in events} == {someone["email"]}
    assert events_of(client, auth_headers, actor=someone["email"], action="state") == []
    assert len(events_of(client, auth_headers, actor=someone["email"], action="create",
                         entity="coil_systems", entity_id=ids[0])) == 1
    # the user's own creation was done by no user: the system
    [created] = events_of(client, auth_headers, actor="system", entity="users",
                          entity_id=someone["id"])
    assert created["actor_id"] is None and created["actor_email"] is None
    assert events_of(client, auth_headers, actor=someone["email"], entity="users") == []


def test_events_are_paginated_with_the_filters(client, auth_headers, someone):
    page = client.get("/api/v1/audit", params={"actor": someone["email"], "limit": 1,
                                               "offset": 1}, headers=auth_headers).json()
    assert page["total"] == 2 and (page["limit"], page["offset"]) == (1, 1)
    assert [e["entity_id"] for e in page["items"]] == [someone["systems"][0]["id"]]
    too_many = client.get("/api/v1/audit", params={"limit": 501}, headers=auth_headers)
    assert too_many.status_code == 422 and "query.limit" in too_many.json()["detail"]


def test_events_are_filtered_by_time_from_inclusive_to_exclusive(client, auth_headers, someone):
    first = someone["systems"][0]["id"]
    [event] = events_of(client, auth_headers, entity="coil_systems", entity_id=first)
    at = datetime.fromisoformat(event["at"])
    assert event["at"].endswith("Z")
    one_us = timedelta(microseconds=1)

    def found(**window) -> bool:
        return [e["id"] for e in events_of(client, auth_headers, entity="coil_systems",
                                           entity_id=first, **window)] == [event["id"]]

    assert found(**{"from": event["at"]}) and found(**{"from": at.isoformat()})
    assert not found(**{"from": (at + one_us).isoformat()})
    assert not found(to=event["at"]) and found(to=(at + one_us).isoformat())
    assert found(**{"from": (at - one_us).isoformat(), "to": (at + one_us).isoformat()})
    # the same instant written with an offset
    assert found(**{"from": at.astimezone(timezone(timedelta(hours=2))).isoformat()})


@pytest.mark.parametrize("path", ["/api/v1/audit", "/api/v1/audit.csv"])
@pytest.mark.parametrize(("params", "message"), [
    ({"from": "2026-12-13T10:00:00"}, "from: 2026-12-13T10:00:00 has no UTC offset; add Z"),
    ({"to": "2026-12-13T10:00:00"}, "to: 2026-12-13T10:00:00 has no UTC offset; add Z"),
    ({"from": "yesterday"}, "query.from"),
    ({"from": "2026-12-14T00:00:00Z", "to": "2026-12-13T00:00:00Z"}, "is before from"),
    ({"entity": "coil_system"}, "entity: 'coil_system' is not a table; use one of"),
    ({"entity_id": "seven"}, "query.entity_id"),
    ({"actor": "nobody@lab.example"}, "actor: no user has the email or id"),
    ({"actor": "999999999"}, "actor: no user has the email or id '999999999'"),
    ({"action": "x" * 41}, "query.action"),
])
def test_a_bad_filter_is_a_422_that_says_what_is_wrong(client, auth_headers, path, params,
                                                      message):
    response = client.get(path, params=params, headers=auth_headers)
    assert response.status_code == 422, response.text
    assert response.headers["content-type"] == "application/json"
    assert message in response.json()["detail"]


def test_the_trail_is_for_signed_in_users_only(client):
    assert client.get("/api/v1/audit").status_code == 401
    assert client.get("/api/v1/audit.csv").status_code == 401


# --- CSV export --------------------------------------------------------------------------


def test_csv_export_has_the_same_filters_oldest_first_and_quoted(client, auth_headers,
                                                                 someone):
    response = client.get("/api/v1/audit.csv", params={"actor": someone["email"]},
                          headers=auth_headers)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/csv")
    assert 'filename="audit.csv"' in response.headers["content-disposition"]
    rows = list(csv.reader(io.StringIO(response.text)))
    assert rows[0] == ["id", "at", "actor_email", "action", "entity", "entity_id", "changes"]
    listed = events_of(client, auth_headers, actor=someone["email"])[::-1]  # oldest first
    assert [int(r[0]) for r in rows[1:]] == [e["id"] for e in listed]
    for row, event in zip(rows[1:], listed, strict=True):
        assert row[1].endswith("Z")
        assert datetime.fromisoformat(row[1]) == datetime.fromisoformat(event["at"])
        assert row[2:6] == [someone["email"], "create", "coil_systems", str(event["entity_id"])]
        assert json.loads(row[6]) == event["changes"]
        assert row[6] == json.dumps(event["changes"], separators=(",", ":"), ensure_ascii=False)
    assert json.loads(rows[2][6])["description"] == 'a "quoted", comma\nand a second line; µT'


def test_csv_export_of_the_system_and_of_nothing(client, auth_headers, someone):
    rows = list(csv.DictReader(io.StringIO(client.get(
        "/api/v1/audit.csv", params={"actor": "system", "entity": "users",
                                     "entity_id": someone["id"]}, headers=auth_headers).text)))
    assert len(rows) == 1 and rows[0]["actor_email"] == ""
    assert json.loads(rows[0]["changes"])["email"] == someone["email"]
    empty = client.get("/api/v1/audit.csv", params={"actor": someone["email"],
                                                    "action": "state"}, headers=auth_headers)
    assert empty.text == "id,at,actor_email,action,entity,entity_id,changes\n"


def test_csv_is_streamed_in_chunks_that_join_to_the_whole(db_session, someone):
    from gausslab.audit import service as audit

    conditions = audit.event_filters(db_session, actor=someone["email"])
    chunks = list(audit.events_csv(db_session, conditions, chunk_rows=1))
    assert len(chunks) == 2  # the header with the first event, then the second
    assert "".join(chunks) == "".join(audit.events_csv(db_session, conditions))


# --- append-only -------------------------------------------------------------------------


def test_no_statement_rewrites_or_removes_one_audit_event(db_session, someone):
    from gausslab.audit.models import AuditEvent

    event_id = db_session.scalar(
        select(AuditEvent.id).where(AuditEvent.entity == "coil_systems",
                                    AuditEvent.entity_id == someone["systems"][0]["id"]))
    original = db_session.execute(text("SELECT actor_id, action, changes::text FROM audit_events "
                                       "WHERE id = :id"), {"id": event_id}).one()
    for statement in ("UPDATE audit_events SET changes = '{}' WHERE id = :id",
                      "UPDATE audit_events SET actor_id = NULL WHERE id = :id",
                      "UPDATE audit_events SET at = now() - interval '1 day' WHERE id = :id",
                      "DELETE FROM audit_events WHERE id = :id"):
        with pytest.raises(DBAPIError, match="audit_events rows are immutable"):
            db_session.execute(text(statement), {"id": event_id})
        db_session.rollback()
    event = db_session.get(AuditEvent, event_id)  # through the ORM too
    event.action = "forged"
    with pytest.raises(DBAPIError, match="immutable"):
        db_session.flush()
    db_session.rollback()
    db_session.delete(db_session.get(AuditEvent, event_id))
    with pytest.raises(DBAPIError, match="immutable"):
        db_session.flush()
    db_session.rollback()
    assert db_session.execute(text("SELECT actor_id, action, changes::text FROM audit_events "
                                   "WHERE id = :id"), {"id": event_id}).one() == original


def test_no_route_changes_or_deletes_an_audit_event(client, auth_headers, someone):
    from gausslab.audit.router import router

    audit_routes = {(route.path, method) for route in router.routes for method in route.methods}
    assert audit_routes == {("/audit", "GET"), ("/audit.csv", "GET")}
    documented = {path: set(operations) for path, operations
                  in client.app.openapi()["paths"].items() if path.startswith("/api/v1/audit")}
    assert documented == {"/api/v1/audit": {"get"}, "/api/v1/audit.csv": {"get"}}

    [event] = events_of(client, auth_headers, entity="coil_systems",
                        entity_id=someone["systems"][0]["id"])
    for path in ("/api/v1/audit", "/api/v1/audit.csv", f"/api/v1/audit/{event['id']}"):
        for method in ("PUT", "PATCH", "DELETE", "POST"):
            response = client.request(method, path, json={"action": "forged"},
                                      headers=auth_headers)
            assert response.status_code in (404, 405), (method, path, response.status_code)
    assert events_of(client, auth_headers, entity="coil_systems",
                     entity_id=someone["systems"][0]["id"]) == [event]
