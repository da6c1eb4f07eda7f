"""Review and certificates on real PostgreSQL: four eyes, approval making the coil system's
next parameter version, issue in three signed renderings, immutability in the API and the
database, amendment, revocation and the public verification that needs no login."""

import base64
import hashlib
import io
import json
import secrets
from datetime import UTC, datetime, timedelta

import pytest
from cryptography.hazmat.primitives.serialization import load_pem_public_key
from pypdf import PdfReader
from sqlalchemy import text

from gausslab.certificates.dcc import dcc_problems
from gausslab.certificates.rounding import reported
from gausslab.certificates.signing import verify
from tests.helpers import bearer, make_user

S_X = 46498.065
U_X = 0.047


@pytest.fixture(scope="module")
def people(client):
    """Bearer headers per person: two technicians, an admin, a reviewer, a signer."""
    out = {}
    for name, role in (("tech", "technician"), ("tech2", "technician"), ("admin", "admin"),
                       ("reviewer", "reviewer"), ("signer", "signer")):
        email, password = make_user(role)
        out[name] = bearer(client, email, password) | {"X-Email": email}
    return out


def solved_run(*, operator_email: str, with_instrument: bool = True) -> int:
    """A solved coil-constant run of a new coil system with a result as the solve writes it."""
    from sqlalchemy import select

    from gausslab.auth.models import User
    from gausslab.db import session_scope
    from gausslab.lab.models import CoilAxis, CoilSystem, Instrument, InstrumentCertificate
    from gausslab.runs.models import Result, Run

    with session_scope() as session:
        operator = session.scalar(select(User).where(User.email == operator_email))
        coil = CoilSystem(name=f"Certified {secrets.token_hex(4)}", kind="braunbek", axes=[
            CoilAxis(name="X", orientation="N-S", approx_constant_nt_per_a=46_500,
                     resistance_ohm=12.0, max_current_a=1.2)])
        started = datetime(2026, 12, 10, 8, tzinfo=UTC)
        run = Run(procedure="coil_constant", state="solved", coil_system=coil,
                  axis=coil.axes[0], operator=operator, station="sim",
                  parameters={"axes": ["X"], "current_a": 0.5, "repetitions": 50,
                              "dead_band_s": 3.0},
                  started_at=started, finished_at=started + timedelta(hours=2))
        if with_instrument:
            gsm = Instrument(kind="overhauser", make="GEM Systems", model="GSM-19",
                             serial=f"C-{secrets.token_hex(3)}", calibration_interval_days=365,
                             calibration_due=datetime.now(UTC).date() + timedelta(days=100))
            gsm.certificates = [InstrumentCertificate(
                issuer="PTB", certificate_number=f"PTB-{secrets.token_hex(3)}",
                calibration_date=datetime.now(UTC).date() - timedelta(days=265),
                due_date=datetime.now(UTC).date() + timedelta(days=100), values=[])]
            run.instruments = [gsm]
        session.add(run)
        session.flush()
        if with_instrument:
            session.execute(text("UPDATE run_instruments SET certificate_id = :c "
                                 "WHERE run_id = :r"),
                            {"c": run.instruments[0].certificates[0].id, "r": run.id})
        session.add(Result(run=run, quantity="coil constant", unit="nT/A", value=S_X,
                           standard_uncertainty=U_X, coverage_factor=2.0,
                           expanded_uncertainty=2 * U_X, software_version="test", details={
                               "n": 50, "n_effective": 48.5, "excluded": [[7, "ambient drift"]],
                               "coverage": "k = 2.00 (t-distribution, ν = 47.5)",
                               "per_repetition_nt_per_a": [S_X + 0.01 * (i % 5 - 2)
                                                           for i in range(50)],
                               "repetition_time_s": [120.0 * i for i in range(50)],
                               "method": "closed form per repetition"}))
        return run.id


def submitted_run(people, **kwargs) -> int:
    run_id = solved_run(operator_email=people["tech"]["X-Email"], **kwargs)
    response = post(people["tech"], f"/api/v1/runs/{run_id}/submit", {"comment": "ready"})
    assert response.status_code == 200, response.text
    return run_id


def approved_run(people, **kwargs) -> int:
    run_id = submitted_run(people, **kwargs)
    response = post(people["reviewer"], f"/api/v1/runs/{run_id}/approve", {})
    assert response.status_code == 200, response.text
    return run_id


CLIENT = None  # the session's TestClient, set by the fixture below for the helpers


@pytest.fixture(autouse=True, scope="module")
def _client(client):
    global CLIENT
    CLIENT = client


def _bearer_only(person: dict) -> dict:
    return {k: v for k, v in person.items() if k != "X-Email"}


def post(person: dict, url: str, body=None):
    return CLIENT.post(url, json=body, headers=_bearer_only(person))


def get(person: dict, url: str, **params):
    return CLIENT.get(url, params=params, headers=_bearer_only(person))


def issue(people, run_id, body=None) -> dict:
    response = post(people["signer"], f"/api/v1/runs/{run_id}/certificate", body)
    assert response.status_code == 200, response.text
    return response.json()


# -- review ---------------------------------------------------------------------------------
def test_nobody_approves_their_own_run(people):
    run_id = solved_run(operator_email=people["admin"]["X-Email"])
    assert post(people["admin"], f"/api/v1/runs/{run_id}/submit", {}).status_code == 200
    own = post(people["admin"], f"/api/v1/runs/{run_id}/approve", {})
    assert own.status_code == 422 and "four eyes" in own.json()["detail"]
    assert get(people["admin"], f"/api/v1/runs/{run_id}").json()["state"] == "submitted"
    # submitting someone else's run does not let the submitter approve it either
    run2 = solved_run(operator_email=people["tech"]["X-Email"])
    assert post(people["admin"], f"/api/v1/runs/{run2}/submit", {}).status_code == 200
    assert post(people["admin"], f"/api/v1/runs/{run2}/approve", {}).status_code == 422
    technician = post(people["tech2"], f"/api/v1/runs/{run2}/approve", {})
    assert technician.status_code == 403  # a technician does not approve at all


def test_a_return_needs_a_comment_and_sends_the_run_back(people):
    run_id = submitted_run(people)
    silent = post(people["reviewer"], f"/api/v1/runs/{run_id}/return", {"comment": ""})
    assert silent.status_code == 422
    assert silent.json()["errors"][0]["loc"][-1] == "comment"
    returned = post(people["reviewer"], f"/api/v1/runs/{run_id}/return",
                    {"comment": "repetition 7 excluded: check the ambient log"})
    assert returned.status_code == 200, returned.text
    assert get(people["tech"], f"/api/v1/runs/{run_id}").json()["state"] == "solved"
    again = post(people["reviewer"], f"/api/v1/runs/{run_id}/approve", {})
    assert again.status_code == 409  # not submitted any more
    assert post(people["tech"], f"/api/v1/runs/{run_id}/submit", {}).status_code == 200
    history = get(people["tech"], f"/api/v1/runs/{run_id}/reviews").json()["items"]
    assert [h["action"] for h in history] == ["submit", "return", "submit"]
    assert history[1]["comment"] == "repetition 7 excluded: check the ambient log"
    assert history[1]["actor_email"] == people["reviewer"]["X-Email"]


def test_approval_makes_the_next_parameter_version(people):
    run_id = submitted_run(people)
    run = get(people["tech"], f"/api/v1/runs/{run_id}").json()
    approved = post(people["reviewer"], f"/api/v1/runs/{run_id}/approve", {"comment": "ok"})
    assert approved.status_code == 200, approved.text
    assert approved.json()["parameter_set_version"] == 1
    versions = get(people["tech"], f"/api/v1/coil-systems/{run['coil_system_id']}"
                   "/parameter-sets").json()["items"]
    assert versions[-1]["version"] == 1 and versions[-1]["source_run_ids"] == [run_id]
    assert versions[-1]["constants"]["X"] == {"value": S_X, "standard_uncertainty": U_X}
    assert versions[-1]["approved_by_email"] == people["reviewer"]["X-Email"]
    assert get(people["tech"], f"/api/v1/runs/{run_id}").json()["state"] == "approved"


# -- issue ----------------------------------------------------------------------------------
def test_only_an_approved_run_gets_a_certificate_and_only_from_a_signer(people):
    run_id = submitted_run(people)
    early = post(people["signer"], f"/api/v1/runs/{run_id}/certificate")
    assert early.status_code == 422 and "approved" in early.json()["detail"]
    post(people["reviewer"], f"/api/v1/runs/{run_id}/approve", {})
    assert post(people["tech"], f"/api/v1/runs/{run_id}/certificate").status_code == 403
    first = issue(people, run_id)
    assert first["status"] == "valid" and first["issued_by_email"] == people["signer"]["X-Email"]
    assert issue(people, run_id)["id"] == first["id"]  # asking again returns it


def test_the_three_files_are_hashed_signed_and_verify(people):
    run_id = approved_run(people)
    certificate = issue(people, run_id, {"customer": {"name": "Geophysical Institute",
                                                      "address": ["Observatory road 3"]}})
    key = get({}, "/api/v1/verify/public-key").json()
    public = load_pem_public_key(key["pem"].encode())
    assert key["key_id"] == certificate["signing_key_id"]
    hashes = {"pdf": certificate["sha256"], "dcc.xml": certificate["dcc_sha256"],
              "json": certificate["json_sha256"]}
    files = {}
    for rendering, digest in hashes.items():
        response = get(people["tech"], f"/api/v1/certificates/{certificate['id']}/{rendering}")
        assert response.status_code == 200
        content = response.content
        assert hashlib.sha256(content).hexdigest() == digest == response.headers[
            "x-content-sha256"]
        signature = response.headers["x-signature-ed25519"]
        assert verify(content, signature, public)
        changed = bytearray(content)
        changed[len(changed) // 2] ^= 0x20
        assert not verify(bytes(changed), signature, public)
        files[rendering] = content
    assert dcc_problems(files["dcc.xml"]) == []
    value, expanded = reported(S_X, 2 * U_X, "nT/A")
    document = json.loads(files["json"])
    assert document["number"] == certificate["number"]
    assert document["results"][0]["printed_value"] == value
    assert value.split()[0].encode() in files["dcc.xml"]

    reader = PdfReader(io.BytesIO(files["pdf"]))
    pages = [page.extract_text() for page in reader.pages]
    for number, page in enumerate(pages, start=1):
        assert certificate["number"] in page
        assert f"page {number} of {len(pages)}" in page
    whole = "\n".join(pages)
    for expected in (f"{value} ± {expanded}", "Geophysical Institute", "Observatory road 3",
                     "The results relate only to the item calibrated.", "GSM-19",
                     "No recommendation on the calibration interval", "Date of issue",
                     "Traceability", people["signer"]["X-Email"], "#7: ambient drift"):
        assert expected in whole, expected


def test_an_issued_certificate_cannot_be_changed_in_the_api_or_the_database(people, db_session):
    certificate = issue(people, approved_run(people))
    routes = {(r.path, m) for r in CLIENT.app.routes for m in getattr(r, "methods", ())}
    assert not any(path.startswith("/api/v1/certificates/{certificate_id}") and method in
                   {"PUT", "PATCH", "DELETE"} for path, method in routes)
    for statement in ("UPDATE certificates SET number = 'forged' WHERE id = :id",
                      "UPDATE certificates SET pdf = ''::bytea WHERE id = :id",
                      "DELETE FROM certificates WHERE id = :id"):
        with pytest.raises(Exception, match="immutable"):
            db_session.execute(text(statement), {"id": certificate["id"]})
        db_session.rollback()


def test_an_amendment_replaces_and_the_old_one_verifies_as_amended(people):
    run_id = approved_run(people)
    old = issue(people, run_id)
    amended = post(people["signer"], f"/api/v1/certificates/{old['id']}/amend",
                   {"reason": "customer address corrected",
                    "customer": {"name": "Geophysical Institute", "address": ["New road 5"]}})
    assert amended.status_code == 201, amended.text
    new = amended.json()
    assert new["replaces_number"] == old["number"] and new["status"] == "valid"
    assert get(people["tech"], f"/api/v1/certificates/{old['id']}").json()["status"] == "amended"
    assert get(people["tech"], f"/api/v1/runs/{run_id}").json()["certificate"]["id"] == new["id"]
    xml = get(people["tech"], f"/api/v1/certificates/{new['id']}/dcc.xml").content
    assert dcc_problems(xml) == []
    assert f"<dcc:replacedUniqueIdentifier>{old['number']}<".encode() in xml
    again = post(people["signer"], f"/api/v1/certificates/{old['id']}/amend", {"reason": "x"})
    assert again.status_code == 409
    public = get({}, f"/api/v1/verify/{old['number']}").json()
    assert public["status"] == "amended" and public["replaced_by_number"] == new["number"]


def test_revocation_with_a_reason_and_public_verification(people, db_session):
    certificate = issue(people, approved_run(people))
    number = certificate["number"]
    valid = get({}, f"/api/v1/verify/{number}")  # no credential
    assert valid.status_code == 200
    assert valid.json()["status"] == "valid"
    assert all(f["signature_valid"] for f in valid.json()["files"])
    assert len(valid.json()["files"]) == 3
    pdf = get(people["tech"], f"/api/v1/certificates/{certificate['id']}/pdf").content
    by_file = CLIENT.post("/api/v1/verify", files={"file": ("c.pdf", io.BytesIO(pdf))}).json()
    assert by_file["found"] and by_file["number"] == number and by_file["uploaded_file"] == "pdf"
    forged = CLIENT.post("/api/v1/verify",
                         files={"file": ("c.pdf", io.BytesIO(pdf[:-1] + b"\x00"))}).json()
    assert forged["found"] is False and "not one issued" in forged["message"]
    unknown = get({}, "/api/v1/verify/GL-1999-999999").json()
    assert unknown["found"] is False

    no_reason = post(people["signer"], f"/api/v1/certificates/{certificate['id']}/revoke",
                     {"reason": ""})
    assert no_reason.status_code == 422
    assert post(people["tech"], f"/api/v1/certificates/{certificate['id']}/revoke",
                {"reason": "x"}).status_code == 403
    revoked = post(people["signer"], f"/api/v1/certificates/{certificate['id']}/revoke",
                   {"reason": "shunt found out of tolerance"})
    assert revoked.status_code == 200 and revoked.json()["status"] == "revoked"
    public = get({}, f"/api/v1/verify/{number}").json()
    assert public["status"] == "revoked"
    assert public["revocation_reason"] == "shunt found out of tolerance"
    assert post(people["signer"], f"/api/v1/certificates/{certificate['id']}/revoke",
                {"reason": "again"}).status_code == 409
    with pytest.raises(Exception, match="immutable"):
        db_session.execute(text("DELETE FROM certificate_revocations WHERE certificate_id = :id"),
                           {"id": certificate["id"]})
    db_session.rollback()
    listed = get(people["tech"], "/api/v1/certificates", status="revoked", q=number).json()
    assert [c["number"] for c in listed["items"]] == [number]
    assert get(people["tech"], "/api/v1/certificates", status="valid",
               q=number).json()["total"] == 0


def test_the_portal_filters_need_utc_times(people):
    naive = get(people["tech"], "/api/v1/certificates", issued_from="2026-12-01T00:00:00")
    assert naive.status_code == 422 and "UTC offset" in naive.json()["detail"]
    later = (datetime.now(UTC) + timedelta(days=1)).isoformat()
    assert get(people["tech"], "/api/v1/certificates",
               issued_from=later).json()["total"] == 0


def test_signatures_in_headers_are_base64_ed25519(people):
    certificate = issue(people, approved_run(people, with_instrument=False))
    response = get(people["tech"], f"/api/v1/certificates/{certificate['id']}/json")
    assert len(base64.b64decode(response.headers["x-signature-ed25519"])) == 64
    document = json.loads(response.content)
    assert "No reference standard" in document["traceability_statement"]


def test_an_amendment_keeps_what_it_does_not_restate(people):
    old = issue(people, approved_run(people), {
        "customer": {"name": "Geophysical Institute", "address": ["Observatory road 3"]},
        "item_identification": "B1-X/2026"})
    new = post(people["signer"], f"/api/v1/certificates/{old['id']}/amend",
               {"reason": "manufacturer added", "item_manufacturer": "Braunbek Coils"}).json()
    document = json.loads(get(people["tech"], f"/api/v1/certificates/{new['id']}/json").content)
    assert document["customer"]["name"] == "Geophysical Institute"
    assert document["customer"]["address"] == ["Observatory road 3"]
    assert document["item_identification"] == "B1-X/2026"
    assert document["item_manufacturer"] == "Braunbek Coils"
    assert document["replaces"] == old["number"]
    assert document["amendment_reason"] == "manufacturer added"
    assert new["procedure"] == "coil_constant" and new["quantity"] == "coil constant"


def test_verification_by_number_ignores_case_and_blanks(people):
    certificate = issue(people, approved_run(people))
    found = get({}, f"/api/v1/verify/ {certificate['number'].lower()} ").json()
    assert found["found"] and found["number"] == certificate["number"]


def test_an_orthogonality_certificate_states_the_angle_in_degrees(people):
    from sqlalchemy import select

    from gausslab.auth.models import User
    from gausslab.db import session_scope
    from gausslab.lab.models import CoilAxis, CoilSystem
    from gausslab.runs.models import Result, Run

    with session_scope() as session:
        operator = session.scalar(select(User).where(User.email == people["tech"]["X-Email"]))
        coil = CoilSystem(name=f"Angles {secrets.token_hex(4)}", kind="helmholtz", axes=[
            CoilAxis(name=n, orientation=o, approx_constant_nt_per_a=46_500, resistance_ohm=12,
                     max_current_a=1.2) for n, o in (("X", "N-S"), ("Y", "E-W"))])
        started = datetime(2026, 12, 11, 8, tzinfo=UTC)
        run = Run(procedure="orthogonality", state="solved", coil_system=coil, operator=operator,
                  station="sim", parameters={"axes": ["X", "Y"], "current_a": [0.5, 0.5],
                                             "repetitions": 3, "dead_band_s": 3.0},
                  started_at=started, finished_at=started + timedelta(minutes=40))
        session.add(run)
        session.flush()
        session.add(Result(run=run, quantity="angle between axes X and Y", unit="deg",
                           value=90.0067, standard_uncertainty=0.0021, coverage_factor=2.0,
                           expanded_uncertainty=0.0042, software_version="test", details={
                               "n": 3, "coverage": "k = 2 (normal distribution)",
                               "per_repetition_deg": [90.0065, None, 90.0069],
                               "repetition_time_s": [0.0, 800.0, 1600.0],
                               "excluded": [[1, "residual too large"]]}))
        run_id = run.id
    assert post(people["tech"], f"/api/v1/runs/{run_id}/submit", {}).status_code == 200
    approved = post(people["reviewer"], f"/api/v1/runs/{run_id}/approve", {}).json()
    assert approved["parameter_set_version"] == 1
    certificate = issue(people, run_id)
    xml = get(people["tech"], f"/api/v1/certificates/{certificate['id']}/dcc.xml").content
    assert dcc_problems(xml) == []
    assert b"<si:unit>\\degree</si:unit>" in xml and b"<si:value>90.0067</si:value>" in xml
    pdf = get(people["tech"], f"/api/v1/certificates/{certificate['id']}/pdf").content
    text = "\n".join(page.extract_text() for page in PdfReader(io.BytesIO(pdf)).pages)
    assert "Angle between axes X and Y: 90.0067 deg ± 0.0042 deg" in text
    assert "#1: residual too large" in text and "Levenberg" in text
