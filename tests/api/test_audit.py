import pytest
from sqlalchemy import text
from sqlalchemy.exc import DBAPIError

from tests.api.test_lab import coil_system_body


def test_writes_are_audited(client, auth_headers):
    me = client.get("/api/v1/auth/me", headers=auth_headers).json()
    created = client.post("/api/v1/coil-systems", json=coil_system_body(),
                          headers=auth_headers).json()
    events = client.get("/api/v1/audit", params={"entity": "coil_systems",
                                                 "entity_id": created["id"]},
                        headers=auth_headers).json()["items"]
    assert len(events) == 1
    assert events[0]["action"] == "create" and events[0]["actor_id"] == me["id"]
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


@pytest.mark.parametrize("table", ["audit_events", "samples"])
def test_append_only_tables_refuse_update_and_delete(db_session, client, auth_headers, table):
    client.post("/api/v1/coil-systems", json=coil_system_body(), headers=auth_headers)
    draft_run_with_a_sample(db_session)
    for statement in (f"UPDATE {table} SET id = id", f"DELETE FROM {table}"):
        with pytest.raises(DBAPIError, match="immutable"):
            db_session.execute(text(statement))
        db_session.rollback()
