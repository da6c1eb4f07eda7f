"""The instrument registry as an accredited lab keeps it: certificates received set the due
date, an instrument out of calibration or out of service blocks a run before anything is
queued, and runs trace to their instruments both ways."""

import hashlib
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


# --- connection and accuracy -------------------------------------------------------------

DMM_SPEC = [{"kind": "ppm_of_reading", "ppm": 35, "note": "1 year"},
            {"kind": "ppm_of_range", "ppm": 5, "range": 10, "unit": "V"}]


def test_connection_and_accuracy_are_stored_and_edited_with_before_and_after(
    client, auth_headers
):
    instrument = make_instrument(client, auth_headers, kind="voltmeter",
                                 connection={"port": "/dev/ttyUSB4", "stopbits": 2},
                                 accuracy=DMM_SPEC)
    assert instrument["connection"] == {"port": "/dev/ttyUSB4", "baudrate": 9600,
                                        "bytesize": 8, "parity": "N", "stopbits": 2,
                                        "timeout_s": 1.0}
    assert instrument["accuracy"] == [
        {"kind": "ppm_of_reading", "ppm": 35.0, "distribution": "rectangular",
         "coverage_factor": 2.0, "note": "1 year"},
        {"kind": "ppm_of_range", "ppm": 5.0, "range": 10.0, "unit": "V",
         "distribution": "rectangular", "coverage_factor": 2.0, "note": ""}]
    url = f"/api/v1/instruments/{instrument['id']}"
    network = {"url": "modbus-tcp://10.0.0.7:502", "device_id": None}  # stored complete
    changed = client.patch(url, headers=auth_headers, json={
        "version": instrument["version"], "connection": {"url": network["url"]},
        "accuracy": [{"kind": "absolute", "value": 2e-6, "unit": "V",
                      "distribution": "normal"}]})
    assert changed.status_code == 200, changed.text
    assert changed.json()["connection"] == network
    assert changed.json()["status"] == "active"  # not given: unchanged
    [event] = [e for e in audit_of(client, auth_headers, "instruments", instrument["id"])
               if e["action"] == "update"]
    assert set(event["changes"]) == {"connection", "accuracy"}
    assert event["changes"]["connection"] == {"before": instrument["connection"],
                                              "after": network}
    assert event["changes"]["accuracy"]["before"] == instrument["accuracy"]
    assert event["changes"]["accuracy"]["after"] == [
        {"kind": "absolute", "value": 2e-6, "unit": "V", "distribution": "normal",
         "coverage_factor": 2.0, "note": ""}]

    cleared = client.patch(url, headers=auth_headers, json={
        "version": changed.json()["version"], "connection": None, "accuracy": None})
    assert cleared.status_code == 200, cleared.text
    assert cleared.json()["connection"] is None and cleared.json()["accuracy"] is None
    stale = client.patch(url, headers=auth_headers,
                         json={"version": changed.json()["version"], "connection": network})
    assert stale.status_code == 409 and stale.json()["detail"].startswith("version:")


@pytest.mark.parametrize(("changes", "where", "why"), [
    ({"connection": {"port": "/dev/ttyUSB0", "stopbits": 3}}, "connection.serial.stopbits",
     "Input should be 1 or 2"),
    ({"connection": {"port": "/dev/ttyUSB0", "parity": "X"}}, "connection.serial.parity",
     "Input should be 'N', 'E' or 'O'"),
    ({"connection": {"port": "/dev/ttyUSB0", "baudrate": 0}}, "connection.serial.baudrate",
     "greater than or equal to 1"),
    ({"connection": {"port": ""}}, "connection.serial.port", "at least 1 character"),
    ({"connection": {"baudrate": 9600}}, "connection.serial.port", "Field required"),
    ({"connection": {"url": "http://10.0.0.5:80"}}, "connection.url.url",
     "must start with one of socket://, rfc2217://, modbus-tcp://"),
    ({"connection": {"url": "socket://10.0.0.5"}}, "connection.url.url",
     "must name a host and a port 1-65535"),
    ({"connection": {"url": "rfc2217://10.0.0.5:99999"}}, "connection.url.url",
     "must name a host and a port 1-65535"),
    ({"connection": {"url": "modbus-tcp://10.0.0.5:502", "baudrate": 9600}},
     "connection.url.baudrate", "Extra inputs are not permitted"),
    ({"connection": {"url": "modbus-tcp://10.0.0.5:502", "device_id": 256}},
     "connection.url.device_id", "less than or equal to 255"),
    ({"accuracy": [{"kind": "ppm_of_reading", "ppm": -1}]}, "accuracy.0.ppm_of_reading.ppm",
     "greater than or equal to 0"),
    ({"accuracy": [DMM_SPEC[0], {"kind": "ppm_of_range", "ppm": 5, "range": 0, "unit": "V"}]},
     "accuracy.1.ppm_of_range.range", "greater than 0"),
    ({"accuracy": [{"kind": "absolute", "value": 0.1}]}, "accuracy.0.absolute.unit",
     "Field required"),
    ({"accuracy": [{"kind": "percent", "value": 1}]}, "accuracy.0",
     "does not match any of the expected tags: 'ppm_of_reading', 'ppm_of_range', 'absolute'"),
    ({"accuracy": [{"kind": "absolute", "value": 0.1, "unit": "nT",
                    "distribution": "triangular"}]}, "accuracy.0.absolute.distribution",
     "'rectangular' or 'normal'"),
    ({"accuracy": []}, "accuracy", "at least 1 item"),
])
def test_bad_connection_or_accuracy_is_422_at_the_field(client, auth_headers, changes, where,
                                                        why):
    body = {"kind": "voltmeter", "make": "Agilent", "model": "34401A",
            "serial": f"V-{secrets.token_hex(4)}"} | changes
    created = client.post("/api/v1/instruments", json=body, headers=auth_headers)
    assert created.status_code == 422, created.text
    assert f"{where}: " in created.json()["detail"] and why in created.json()["detail"]
    instrument = make_instrument(client, auth_headers)
    patched = client.patch(f"/api/v1/instruments/{instrument['id']}", headers=auth_headers,
                           json={"version": instrument["version"], **changes})
    assert patched.status_code == 422, patched.text
    assert f"{where}: " in patched.json()["detail"] and why in patched.json()["detail"]


def test_a_ppm_that_is_not_finite_is_422(client, auth_headers):
    body = ('{"kind": "voltmeter", "make": "Agilent", "model": "34401A", "serial": "NaN-1", '
            '"accuracy": [{"kind": "ppm_of_reading", "ppm": NaN}]}')
    response = client.post("/api/v1/instruments", content=body, headers={
        **auth_headers, "Content-Type": "application/json"})
    assert response.status_code == 422, response.text
    assert "accuracy.0.ppm_of_reading.ppm: Input should be a finite number" in (
        response.json()["detail"])


# --- calibration state, filters and search --------------------------------------------------

@pytest.mark.parametrize(("due_in_days", "status", "state"), [
    (0, "active", "due_soon"),  # due today: still usable, and due soon
    (30, "active", "due_soon"),
    (31, "active", "in_calibration"),
    (-1, "active", "overdue"),
    (None, "active", "no_due_date"),
    (-1, "out_of_service", "not_active"),
    (400, "sent_for_calibration", "not_active"),
])
def test_calibration_state_and_days_until_due(client, auth_headers, due_in_days, status, state):
    token = secrets.token_hex(4)
    due = None if due_in_days is None else str(TODAY + timedelta(days=due_in_days))
    instrument = make_instrument(client, auth_headers, serial=f"CS-{token}", status=status,
                                 calibration_due=due)
    assert instrument["calibration_state"] == state
    assert instrument["days_until_due"] == due_in_days
    detail = client.get(f"/api/v1/instruments/{instrument['id']}", headers=auth_headers).json()
    assert (detail["calibration_state"], detail["days_until_due"]) == (state, due_in_days)
    # The list filter says the same, in SQL: found under its state, and under no other.
    for candidate in ("in_calibration", "due_soon", "overdue", "no_due_date", "not_active"):
        page = client.get("/api/v1/instruments", headers=auth_headers,
                          params={"q": token, "calibration_state": candidate}).json()
        assert page["total"] == (1 if candidate == state else 0), candidate


def test_filters_and_search_page_in_sql(client, auth_headers):
    token = secrets.token_hex(4)
    made = [make_instrument(client, auth_headers, serial=f"F-{token}-{n}", kind=kind,
                            status=status)
            for n, (kind, status) in enumerate([
                ("overhauser", "active"), ("overhauser", "retired"), ("voltmeter", "active"),
                ("voltmeter", "active"), ("imu", "active")])]
    assert made[4]["kind"] == "imu"

    def page(**params):
        response = client.get("/api/v1/instruments", headers=auth_headers, params=params)
        assert response.status_code == 200, response.text
        return response.json()

    first = page(q=f"f-{token.upper()}", limit=2)  # case-insensitive, part of the serial
    assert first["total"] == 5 and len(first["items"]) == 2
    rest = page(q=token, limit=2, offset=2)["items"] + page(q=token, limit=2, offset=4)["items"]
    assert len(rest) == 3
    assert {i["id"] for i in first["items"] + rest} == {i["id"] for i in made}
    assert page(q=token, kind="voltmeter")["total"] == 2
    assert page(q=token, status="retired")["items"][0]["id"] == made[1]["id"]
    assert page(q=token, kind="overhauser", status="active", limit=1)["total"] == 1
    assert page(q=token, calibration_state="not_active")["total"] == 1
    assert page(q=token, calibration_state="due_soon")["total"] == 4  # due in 30 days

    # make and model match too; a wildcard is a character, not a pattern
    maker = make_instrument(client, auth_headers, make=f"Acme_{token}", model="M%1")
    assert [i["id"] for i in page(q=f"acme_{token}")["items"]] == [maker["id"]]
    assert page(q=f"acme%{token}")["total"] == 0
    assert maker["id"] in {i["id"] for i in page(q="M%1", limit=500)["items"]}
    assert page(q="   ", limit=1)["total"] == page(limit=1)["total"]  # blank: no filter

    for bad in ({"kind": "teapot"}, {"status": "broken"}, {"calibration_state": "fine"}):
        response = client.get("/api/v1/instruments", headers=auth_headers, params=bad)
        assert response.status_code == 422
        assert response.json()["detail"].startswith(f"query.{next(iter(bad))}:")


# --- certificate documents ---------------------------------------------------------------

PDF = b"%PDF-1.7\n%\xe2\xe3\xcf\xd3\n1 0 obj << /Type /Catalog >> endobj\n" + bytes(range(256))
XML = ("\ufeff \n<?xml version='1.0' encoding='UTF-8'?>\n<dcc:digitalCalibrationCertificate "
       "xmlns:dcc='https://ptb.de/dcc'/>\n").encode()


def received(client, headers, **instrument_changes) -> tuple[dict, dict]:
    instrument = make_instrument(client, headers, **instrument_changes)
    added = client.post(f"/api/v1/instruments/{instrument['id']}/certificates",
                        json=certificate(), headers=headers)
    assert added.status_code == 201, added.text
    return instrument, added.json()


def file_url(instrument: dict, cert: dict) -> str:
    return f"/api/v1/instruments/{instrument['id']}/certificates/{cert['id']}/file"


def test_a_certificate_document_round_trips_with_its_hash(client, auth_headers):
    instrument, cert = received(client, auth_headers)
    assert (cert["file_name"], cert["file_media_type"], cert["file_sha256"]) == (None,) * 3
    assert client.get(file_url(instrument, cert), headers=auth_headers).status_code == 404

    stored = client.put(file_url(instrument, cert), headers=auth_headers,
                        files={"file": ("C:\\scans\\..\\PTB 2026-0815.pdf", PDF, "text/plain")})
    assert stored.status_code == 200, stored.text
    sha256 = hashlib.sha256(PDF).hexdigest()
    assert stored.json() | {"file_name": "PTB 2026-0815.pdf", "file_sha256": sha256,
                            "file_media_type": "application/pdf"} == stored.json()
    assert stored.json()["id"] == cert["id"] and "file_content" not in stored.json()

    fetched = client.get(file_url(instrument, cert), headers=auth_headers)
    assert fetched.status_code == 200
    assert fetched.content == PDF and hashlib.sha256(fetched.content).hexdigest() == sha256
    assert fetched.headers["content-type"] == "application/pdf"  # as detected, not as sent
    assert fetched.headers["content-disposition"] == (
        'attachment; filename="PTB 2026-0815.pdf"; filename*=UTF-8\'\'PTB%202026-0815.pdf')
    assert fetched.headers["x-content-sha256"] == sha256

    listed = client.get(f"/api/v1/instruments/{instrument['id']}/certificates",
                        headers=auth_headers).json()["items"]
    assert listed[0]["file_sha256"] == sha256 and "file_content" not in listed[0]
    detail = client.get(f"/api/v1/instruments/{instrument['id']}", headers=auth_headers).json()
    assert detail["certificates"][0]["file_name"] == "PTB 2026-0815.pdf"
    [event] = [e for e in audit_of(client, auth_headers, "instrument_certificates", cert["id"])
               if e["action"] == "file_attached"]
    assert event["changes"] == {"file_name": "PTB 2026-0815.pdf", "file_sha256": sha256,
                                "file_media_type": "application/pdf", "size_bytes": len(PDF)}

    again = client.put(file_url(instrument, cert), headers=auth_headers,
                       files={"file": ("other.pdf", PDF + b"changed", "application/pdf")})
    assert again.status_code == 409
    assert again.json()["detail"].startswith("file: certificate ")
    assert "is never replaced" in again.json()["detail"]
    assert client.get(file_url(instrument, cert), headers=auth_headers).content == PDF


def test_an_xml_certificate_with_a_byte_order_mark_is_accepted(client, auth_headers):
    instrument, cert = received(client, auth_headers)
    stored = client.put(file_url(instrument, cert), headers=auth_headers,
                        files={"file": ("Kalibrierschein_ü.xml", XML, "application/xml")})
    assert stored.status_code == 200, stored.text
    assert stored.json()["file_media_type"] == "application/xml"
    fetched = client.get(file_url(instrument, cert), headers=auth_headers)
    assert fetched.content == XML and fetched.headers["content-type"].startswith(
        "application/xml")
    assert fetched.headers["content-disposition"] == (
        'attachment; filename="Kalibrierschein__.xml"; '
        "filename*=UTF-8''Kalibrierschein_%C3%BC.xml")


@pytest.mark.parametrize(("name", "content", "status", "why"), [
    ("cert.docx", b"PK\x03\x04\x14\x00\x06\x00" + bytes(100), 422, "file: not a PDF"),
    ("cert.pdf", b"  %PDF-1.7 late header", 422, "file: not a PDF"),
    ("cert.txt", b"calibrated: 1.000012 ohm", 422, "file: not a PDF"),
    ("empty.pdf", b"", 422, "file: the document is empty"),
    ("huge.pdf", b"%PDF-1.7\n" + bytes(20 * 1024 * 1024), 413,
     "file: the document is larger than the 20 MB (20971520 bytes) that may be stored"),
])
def test_a_document_that_is_not_pdf_or_xml_or_too_large_is_refused(
    client, auth_headers, name, content, status, why
):
    instrument, cert = received(client, auth_headers)
    refused = client.put(file_url(instrument, cert), headers=auth_headers,
                         files={"file": (name, content, "application/pdf")})
    assert refused.status_code == status, refused.text
    assert refused.json() == {"detail": why} if status == 413 else why in refused.json()["detail"]
    assert client.get(file_url(instrument, cert), headers=auth_headers).status_code == 404
    # nothing stored: a proper document may still follow
    assert client.put(file_url(instrument, cert), headers=auth_headers,
                      files={"file": ("ok.pdf", PDF, "application/pdf")}).status_code == 200


def test_a_certificate_of_another_instrument_is_404(client, auth_headers):
    instrument, cert = received(client, auth_headers)
    other, _ = received(client, auth_headers)
    wrong = file_url(other, cert)
    for response in (client.put(wrong, headers=auth_headers,
                                files={"file": ("c.pdf", PDF, "application/pdf")}),
                     client.get(wrong, headers=auth_headers)):
        assert response.status_code == 404
        assert response.json() == {
            "detail": f"certificate {cert['id']} of instrument {other['id']} does not exist"}
    missing = f"/api/v1/instruments/{instrument['id']}/certificates/2147480000/file"
    assert client.get(missing, headers=auth_headers).status_code == 404
    assert client.get(file_url({"id": 2147480000}, cert), headers=auth_headers).json() == {
        "detail": "instrument 2147480000 does not exist"}
    no_file = client.put(file_url(instrument, cert), headers=auth_headers)
    assert no_file.status_code == 422 and "file" in no_file.json()["detail"]
    assert client.get(file_url(instrument, cert), headers=auth_headers).json() == {
        "detail": f"certificate {cert['id']} of instrument {instrument['id']} has no "
                  "document stored"}


def test_listing_certificates_never_loads_the_documents(client, auth_headers, db_session):
    from sqlalchemy import inspect
    from sqlalchemy.exc import InvalidRequestError

    from gausslab.lab import service
    from gausslab.lab.models import Instrument

    instrument, cert = received(client, auth_headers)
    assert client.put(file_url(instrument, cert), headers=auth_headers,
                      files={"file": ("c.pdf", PDF, "application/pdf")}).status_code == 200
    [listed] = db_session.scalars(service.certificates_query(instrument["id"])).all()
    assert "file_content" in inspect(listed).unloaded and listed.file_sha256 is not None
    with pytest.raises(InvalidRequestError, match="file_content"):
        _ = listed.file_content  # the list query refuses to fetch it
    db_session.expunge_all()
    [related] = db_session.get(Instrument, instrument["id"]).certificates  # the detail page
    assert "file_content" in inspect(related).unloaded
    assert service.certificate_file(db_session, instrument["id"], cert["id"])[1] == PDF


# --- the certificate in force per run -----------------------------------------------------

def test_a_run_records_each_instruments_certificate_in_force(client, auth_headers, demo_system):
    magnetometer = make_instrument(client, auth_headers)
    url = f"/api/v1/instruments/{magnetometer['id']}/certificates"
    old = client.post(url, headers=auth_headers, json=certificate(
        calibration_date=str(TODAY - timedelta(days=200)))).json()
    newest = client.post(url, headers=auth_headers, json=certificate(
        calibration_date=str(TODAY - timedelta(days=20)))).json()
    source = make_instrument(client, auth_headers, kind="current_source")  # none on file
    run = client.post("/api/v1/runs", headers=auth_headers, json={
        "coil_system_id": demo_system["id"], **COIL_CONSTANT,
        "instrument_ids": [magnetometer["id"], source["id"]]})
    assert run.status_code == 201, run.text
    run = run.json()
    try:
        in_force = {i["id"]: i["certificate_in_force"] for i in run["instruments"]}
        assert in_force == {magnetometer["id"]: {
            "id": newest["id"], "issuer": "PTB",
            "certificate_number": newest["certificate_number"],
            "calibration_date": newest["calibration_date"], "due_date": newest["due_date"]},
            source["id"]: None}
        assert old["id"] != newest["id"]
        [created] = [e for e in audit_of(client, auth_headers, "runs", run["id"])
                     if e["action"] == "create"]
        assert created["changes"]["certificate_ids"] == [newest["id"], None]

        # Certificates entered afterwards, older or newer, never change what the run used.
        for days in (100, 5):
            assert client.post(url, headers=auth_headers, json=certificate(
                calibration_date=str(TODAY - timedelta(days=days)))).status_code == 201
        for fetched in (client.get(f"/api/v1/runs/{run['id']}", headers=auth_headers).json(),
                        next(r for r in client.get(
                            f"/api/v1/instruments/{magnetometer['id']}/runs",
                            headers=auth_headers).json()["items"] if r["id"] == run["id"])):
            assert {i["id"]: i["certificate_in_force"] and i["certificate_in_force"]["id"]
                    for i in fetched["instruments"]} == {magnetometer["id"]: newest["id"],
                                                         source["id"]: None}
    finally:
        client.post(f"/api/v1/runs/{run['id']}/abort", headers=auth_headers)

    later = client.post("/api/v1/runs", headers=auth_headers, json={
        "coil_system_id": demo_system["id"], **COIL_CONSTANT,
        "instrument_ids": [magnetometer["id"]]}).json()
    try:  # a run created now uses the newest calibration, 5 days ago
        [used] = later["instruments"]
        assert used["certificate_in_force"]["calibration_date"] == str(
            TODAY - timedelta(days=5))
    finally:
        client.post(f"/api/v1/runs/{later['id']}/abort", headers=auth_headers)


def test_the_reverse_trace_lists_the_certificates_the_runs_produced(
    client, auth_headers, demo_system, db_session
):
    """Impact review: an instrument found out of tolerance → the runs that used it → the
    certificates we issued from them."""
    from gausslab.certificates.models import Certificate
    from gausslab.runs.models import Result, Run, RunState

    instrument, received_cert = received(client, auth_headers)
    run = client.post("/api/v1/runs", headers=auth_headers, json={
        "coil_system_id": demo_system["id"], **COIL_CONSTANT,
        "instrument_ids": [instrument["id"]]}).json()
    stored = db_session.get(Run, run["id"])
    stored.state = RunState.solved  # as a solve leaves it (no worker in this test)
    result = Result(run_id=run["id"], quantity="coil constant", unit="nT/A", value=46498.1,
                    standard_uncertainty=0.35, coverage_factor=2.0, expanded_uncertainty=0.7,
                    details={}, software_version="test")
    db_session.add(result)
    db_session.flush()
    issued = Certificate(number=f"GL-TEST-{secrets.token_hex(4)}", result_id=result.id,
                         issued_by_id=stored.operator_id, sha256="0" * 64, pdf=b"%PDF-1.7")
    db_session.add(issued)
    db_session.commit()

    trace = client.get(f"/api/v1/instruments/{instrument['id']}/runs",
                       headers=auth_headers).json()
    assert trace["total"] == 1
    [used] = trace["items"]
    assert used["id"] == run["id"] and used["state"] == "solved"
    assert used["certificate"]["number"] == issued.number
    assert used["certificate"]["result_id"] == result.id
    assert used["instruments"][0]["certificate_in_force"]["id"] == received_cert["id"]


def test_the_demo_instruments_form_a_full_chain_and_seeding_again_adds_nothing(
    client, auth_headers, demo_data
):
    from gausslab.db import session_scope
    from gausslab.lab.accuracy import half_width
    from gausslab.seed import DEMO_SHUNT_CERTIFICATE, seed_demo

    def demo_instruments():
        page = client.get("/api/v1/instruments", headers=auth_headers,
                          params={"q": "SIM-", "limit": 500}).json()
        return {i["serial"]: i for i in page["items"]}

    before = demo_instruments()
    with session_scope() as session:
        seed_demo(session)  # idempotent
    assert demo_instruments() == before
    assert {"SIM-19001", "SIM-6243-X", "SIM-6243-Y", "SIM-6243-Z", "SIM-34401-1",
            "SIM-742A-1"} <= set(before)
    gsm19, dmm, shunt = before["SIM-19001"], before["SIM-34401-1"], before["SIM-742A-1"]
    assert half_width(gsm19["accuracy"], 48_000.0, unit="nT") == pytest.approx(0.1)
    assert half_width(dmm["accuracy"], 5.0, unit="V") == pytest.approx(225e-6)
    assert half_width(before["SIM-6243-X"]["accuracy"], 0.95, unit="A") == pytest.approx(
        195e-6)
    assert dmm["connection"]["stopbits"] == 2 and gsm19["connection"]["port"] == "/dev/ttyUSB0"
    detail = client.get(f"/api/v1/instruments/{shunt['id']}", headers=auth_headers).json()
    [received_cert] = detail["certificates"]
    assert received_cert["values"] == DEMO_SHUNT_CERTIFICATE["values"]
    assert detail["calibration_state"] == "in_calibration"
    assert detail["calibration_due"] == received_cert["due_date"]
