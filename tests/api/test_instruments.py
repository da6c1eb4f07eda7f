"""The instrument registry as an accredited lab keeps it: certificates received set the due
date, an instrument out of calibration or out of service blocks a run before anything is
queued, and runs trace to their instruments both ways."""

import secrets
from datetime import UTC, datetime, timedelta

import pytest

TODAY = datetime.now(UTC).date()
COIL_CONSTANT = {"axis": "X", "current_a": 0.5, "repetitions": 2, "dwell_s": 5,
                 "dead_band_s": 1}


@pytest.fixture(scope="module")
def demo_system(client, auth_headers, demo_data):
    systems = client.get("/api/v1/coil-systems", headers=auth_headers).json()["items"]
    return next(s for s in systems if "virtual lab" in s["name"])


def make_instrument(client, headers, **changes) -> dict:
    body = {"kind": "overhauser", "make": "GEM Systems", "model": "GSM-19",
            "serial": f"T-{secrets.token_hex(4)}", "calibration_interval_days": 365,
            "calibration_due": str(TODAY + timedelta(days=30))} | changes
    created = client.post("/api/v1/instruments", json=body, headers=headers)
    assert created.status_code == 201, created.text
    return created.json()


def certificate(**changes) -> dict:
    return {"issuer": "PTB", "certificate_number": f"PTB-{secrets.token_hex(4)}",
            "calibration_date": str(TODAY - timedelta(days=10)),
            "values": [{"quantity": "total field offset", "value": 0.12, "unit": "nT",
                        "expanded_uncertainty": 0.05}]} | changes


def run_count(client, headers) -> int:
    return client.get("/api/v1/runs", headers=headers).json()["total"]


def audit_of(client, headers, entity: str, entity_id: int) -> list[dict]:
    page = client.get("/api/v1/audit", headers=headers,
                      params={"entity": entity, "entity_id": entity_id})
    assert page.status_code == 200, page.text
    return page.json()["items"]


def test_a_certificate_received_sets_the_due_date_from_the_interval(client, auth_headers):
    instrument = make_instrument(client, auth_headers)
    body = certificate()
    added = client.post(f"/api/v1/instruments/{instrument['id']}/certificates", json=body,
                        headers=auth_headers)
    assert added.status_code == 201, added.text
    due = str(TODAY - timedelta(days=10) + timedelta(days=365))
    assert added.json()["due_date"] == due
    assert added.json()["values"][0]["coverage_factor"] == 2.0

    detail = client.get(f"/api/v1/instruments/{instrument['id']}", headers=auth_headers).json()
    assert detail["calibration_due"] == due
    assert [c["certificate_number"] for c in detail["certificates"]] == [
        body["certificate_number"]]
    listed = client.get(f"/api/v1/instruments/{instrument['id']}/certificates",
                        headers=auth_headers).json()
    assert listed["total"] == 1 and listed["items"][0]["due_date"] == due

    [update, *_] = [e for e in audit_of(client, auth_headers, "instruments", instrument["id"])
                    if e["action"] == "certificate_received"]
    assert update["changes"] == {"calibration_due": {
        "before": instrument["calibration_due"], "after": due}}


def test_a_given_due_date_wins_and_an_older_calibration_leaves_the_due_date(
    client, auth_headers
):
    instrument = make_instrument(client, auth_headers)
    url = f"/api/v1/instruments/{instrument['id']}/certificates"
    given = str(TODAY + timedelta(days=100))
    assert client.post(url, json=certificate(due_date=given),
                       headers=auth_headers).json()["due_date"] == given
    older = certificate(calibration_date=str(TODAY - timedelta(days=400)))
    assert client.post(url, json=older, headers=auth_headers).status_code == 201
    detail = client.get(f"/api/v1/instruments/{instrument['id']}", headers=auth_headers).json()
    assert detail["calibration_due"] == given
    assert [c["calibration_date"] for c in detail["certificates"]] == [
        str(TODAY - timedelta(days=10)), str(TODAY - timedelta(days=400))]


def test_bad_certificates_and_instruments_are_422_naming_the_field(client, auth_headers):
    instrument = make_instrument(client, auth_headers)
    url = f"/api/v1/instruments/{instrument['id']}/certificates"
    future = client.post(url, json=certificate(calibration_date=str(TODAY + timedelta(days=1))),
                         headers=auth_headers)
    assert future.status_code == 422
    assert future.json()["detail"].startswith("calibration_date:")
    assert "is in the future" in future.json()["detail"]

    early = client.post(url, json=certificate(due_date=str(TODAY - timedelta(days=20))),
                        headers=auth_headers)
    assert early.status_code == 422 and "due_date" in early.json()["detail"]

    bad_value = certificate()
    bad_value["values"][0]["expanded_uncertainty"] = -1
    response = client.post(url, json=bad_value, headers=auth_headers)
    assert response.status_code == 422
    assert "values.0.expanded_uncertainty" in response.json()["detail"]

    no_interval = make_instrument(client, auth_headers, calibration_interval_days=None)
    response = client.post(f"/api/v1/instruments/{no_interval['id']}/certificates",
                           json=certificate(), headers=auth_headers)
    assert response.status_code == 422
    assert response.json()["detail"].startswith("due_date:")

    negative = client.post("/api/v1/instruments", headers=auth_headers, json={
        "kind": "voltmeter", "make": "Keysight", "model": "34465A", "serial": "N-1",
        "calibration_interval_days": -30})
    assert negative.status_code == 422
    assert "calibration_interval_days" in negative.json()["detail"]
    for patch in ({"status": "broken"}, {"status": None}, {"calibration_interval_days": 0}):
        response = client.patch(f"/api/v1/instruments/{instrument['id']}",
                                json={"version": instrument["version"], **patch},
                                headers=auth_headers)
        assert response.status_code == 422, patch
        assert next(iter(patch)) in response.json()["detail"]

    assert client.get("/api/v1/instruments/2147480000", headers=auth_headers).status_code == 404
    again = certificate()
    assert client.post(url, json=again, headers=auth_headers).status_code == 201
    assert client.post(url, json=again, headers=auth_headers).status_code == 409


def test_a_status_change_is_audited_before_and_after(client, auth_headers):
    instrument = make_instrument(client, auth_headers)
    changed = client.patch(f"/api/v1/instruments/{instrument['id']}",
                           json={"version": instrument["version"], "status": "out_of_service"},
                           headers=auth_headers)
    assert changed.status_code == 200, changed.text
    assert changed.json()["status"] == "out_of_service"
    assert changed.json()["calibration_interval_days"] == 365  # not given: unchanged
    [event] = [e for e in audit_of(client, auth_headers, "instruments", instrument["id"])
               if e["action"] == "update"]
    assert event["changes"] == {"status": {"before": "active", "after": "out_of_service"}}


@pytest.mark.parametrize(("changes", "status", "why"), [
    ({"calibration_due": str(TODAY - timedelta(days=1))}, None,
     f"was due for calibration on {TODAY - timedelta(days=1)}"),
    ({"calibration_due": None}, None, "has no calibration due date"),
    ({}, "out_of_service", "is out of service, not active"),
    ({}, "sent_for_calibration", "is sent for calibration, not active"),
])
def test_an_instrument_out_of_calibration_blocks_the_run_before_it_is_queued(
    client, auth_headers, demo_system, changes, status, why
):
    good = make_instrument(client, auth_headers)
    bad = make_instrument(client, auth_headers, **changes)
    if status:
        client.patch(f"/api/v1/instruments/{bad['id']}",
                     json={"version": bad["version"], "status": status}, headers=auth_headers)
    before = run_count(client, auth_headers)
    refused = client.post("/api/v1/runs", headers=auth_headers, json={
        "coil_system_id": demo_system["id"], **COIL_CONSTANT,
        "instrument_ids": [good["id"], bad["id"], 2147480000]})
    assert refused.status_code == 422, refused.text
    label = f"GEM Systems GSM-19 {bad['serial']}"
    assert refused.json()["detail"] == (
        f"instrument_ids: {label} {why}; instrument 2147480000 does not exist")
    assert run_count(client, auth_headers) == before
    assert client.get(f"/api/v1/instruments/{bad['id']}/runs",
                      headers=auth_headers).json()["total"] == 0


def test_a_run_traces_to_its_instruments_and_back(client, auth_headers, demo_system):
    magnetometer = make_instrument(client, auth_headers)
    source = make_instrument(client, auth_headers, kind="current_source",
                             calibration_due=str(TODAY))  # due today: still usable
    started = client.post("/api/v1/runs", headers=auth_headers, json={
        "coil_system_id": demo_system["id"], **COIL_CONSTANT,
        "instrument_ids": [source["id"], magnetometer["id"], source["id"]]})
    assert started.status_code == 201, started.text
    run = started.json()
    try:
        assert [i["id"] for i in run["instruments"]] == [magnetometer["id"], source["id"]]
        assert "instrument_ids" not in run["parameters"]
        fetched = client.get(f"/api/v1/runs/{run['id']}", headers=auth_headers).json()
        assert fetched["instruments"] == run["instruments"]

        trace = client.get(f"/api/v1/instruments/{magnetometer['id']}/runs",
                           headers=auth_headers).json()
        assert [r["id"] for r in trace["items"]] == [run["id"]] and trace["total"] == 1
        [created] = [e for e in audit_of(client, auth_headers, "runs", run["id"])
                     if e["action"] == "create"]
        assert created["changes"]["instrument_ids"] == [magnetometer["id"], source["id"]]
    finally:  # leave nothing queued for a station worker
        client.post(f"/api/v1/runs/{run['id']}/abort", headers=auth_headers)


def test_a_run_without_instruments_still_starts(client, auth_headers, demo_system):
    started = client.post("/api/v1/runs", headers=auth_headers, json={
        "coil_system_id": demo_system["id"], **COIL_CONSTANT})
    assert started.status_code == 201, started.text
    assert started.json()["instruments"] == []
    client.post(f"/api/v1/runs/{started.json()['id']}/abort", headers=auth_headers)


def test_unknown_instrument_is_404(client, auth_headers):
    for path in ("", "/certificates", "/runs"):
        response = client.get(f"/api/v1/instruments/2147480000{path}", headers=auth_headers)
        assert response.status_code == 404
        assert response.json() == {"detail": "instrument 2147480000 does not exist"}



def test_concurrent_edits_never_lose_an_update(client, auth_headers):
    instrument = make_instrument(client, auth_headers)
    url = f"/api/v1/instruments/{instrument['id']}"
    # Two people read version 1; the first edit wins, the second is refused, not merged.
    first = client.patch(url, headers=auth_headers,
                         json={"version": instrument["version"], "status": "out_of_service"})
    assert first.status_code == 200 and first.json()["version"] == instrument["version"] + 1
    second = client.patch(url, headers=auth_headers,
                          json={"version": instrument["version"], "calibration_interval_days": 30})
    assert second.status_code == 409
    assert "changed by someone else since version 1; reload it" in second.json()["detail"]
    now = client.get(url, headers=auth_headers).json()
    assert now["status"] == "out_of_service" and now["calibration_interval_days"] == 365
    # A certificate received moves the due date: that is a change too.
    assert client.post(f"{url}/certificates", json=certificate(),
                       headers=auth_headers).status_code == 201
    stale = client.patch(url, headers=auth_headers,
                         json={"version": now["version"], "status": "active"})
    assert stale.status_code == 409
    missing = client.patch(url, headers=auth_headers, json={"status": "active"})
    assert missing.status_code == 422 and "version" in missing.json()["detail"]


def test_a_write_racing_between_read_and_update_is_refused(client, auth_headers, db_session):
    """The version check in the UPDATE itself: a copy read before another request's edit
    cannot overwrite it, even when it passed the service's own check."""
    from gausslab.errors import Conflict
    from gausslab.lab import service
    from gausslab.lab.models import Instrument
    from gausslab.lab.schemas import InstrumentUpdate

    instrument = make_instrument(client, auth_headers)
    stale = db_session.get(Instrument, instrument["id"])  # read: version 1
    assert client.patch(f"/api/v1/instruments/{instrument['id']}", headers=auth_headers,
                        json={"version": 1, "status": "retired"}).status_code == 200
    with pytest.raises(Conflict, match="changed by someone else"):
        service.update_instrument(db_session, instrument["id"],
                                  InstrumentUpdate(version=1, status="out_of_service"),
                                  actor=None)
    db_session.rollback()
    assert db_session.get(Instrument, instrument["id"]).status == "retired"
    assert stale is not None
