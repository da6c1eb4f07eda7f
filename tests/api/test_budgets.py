"""Uncertainty budgets: templates per procedure (built-in version 1, new versions by a
reviewer), each run's budget resolved from its instruments' accuracy, the shunt's certificate
in force and the site's ambient noise, edited as new versions until the solve starts, and the
coil-constant solve evaluating the newest version by GUM (type A + type B) and Monte Carlo.

Solved runs come from imported time records (the PTB-like record of test_records.py), made
by the import service and solved by the worker's ``solve`` in this process, as
tests/workers/test_procedure_solves.py does: nothing is queued for a worker."""

import json
import math
import secrets
import threading
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from tests.api.test_lab import coil_system_body
from tests.api.test_records import (
    CURRENT,
    R_SHUNT,
    S_X,
    T0,
    iaga_text,
    ptb_sequence,
    voltmeter_csv,
)
from tests.helpers import bearer, make_user

TODAY = datetime.now(UTC).date()
KEYS = {
    "coil_constant": ["voltmeter", "shunt", "current", "magnetometer", "ambient_stability",
                      "repeatability"],
    "orthogonality": ["current", "magnetometer", "ambient_stability", "constant_X",
                      "constant_Y", "constant_Z", "repeatability"],
    "magnetometer": ["current", "magnetometer", "ambient_stability", "constant_X",
                     "constant_Y", "constant_Z", "angle_XY", "angle_XZ", "angle_YZ",
                     "repeatability"],
    "ambient_survey": ["magnetometer", "resolution", "repeatability"],
}
GSM19 = [{"kind": "absolute", "value": 0.1, "unit": "nT"}]  # ±0.1 nT, rectangular
DMM_34401A = [{"kind": "ppm_of_reading", "ppm": 35},  # 10 V range, 1 year
              {"kind": "ppm_of_range", "ppm": 5, "range": 10, "unit": "V"}]
DVM_3458A = [{"kind": "ppm_of_reading", "ppm": 8},  # 1 V range (thesis 3.5)
             {"kind": "ppm_of_range", "ppm": 0.3, "range": 1, "unit": "V"}]
SHUNT_U = 4e-6  # Ω, k = 2
NOISE_PP = 4.0  # nT: the site's largest 5-minute peak-to-peak → ±2 nT (PTB, thesis)


# --- fixtures and helpers --------------------------------------------------------------------


@pytest.fixture(scope="module")
def reviewer(client):
    return bearer(client, *make_user("reviewer"))


def instrument(client, headers, kind, make, model, accuracy=None, **changes) -> dict:
    body = {"kind": kind, "make": make, "model": model, "serial": f"B-{secrets.token_hex(4)}",
            "calibration_interval_days": 365,
            "calibration_due": str(TODAY + timedelta(days=300))} | changes
    if accuracy is not None:
        body["accuracy"] = accuracy
    created = client.post("/api/v1/instruments", json=body, headers=headers)
    assert created.status_code == 201, created.text
    return created.json()


@pytest.fixture(scope="module")
def lab(client, auth_headers):
    """A PTB-like coil system at a surveyed site, and its instruments (the shunt with a
    certificate in force)."""
    site = client.post("/api/v1/sites", headers=auth_headers,
                       json={"name": f"Braunbek hall {secrets.token_hex(3)}"})
    assert site.status_code == 201, site.text
    site = site.json()
    older = client.post(f"/api/v1/sites/{site['id']}/surveys", headers=auth_headers, json={
        "measured_at": (datetime.now(UTC) - timedelta(days=40)).isoformat(),
        "noise_peak_to_peak_nt": 9.0})
    newest = client.post(f"/api/v1/sites/{site['id']}/surveys", headers=auth_headers, json={
        "measured_at": (datetime.now(UTC) - timedelta(days=2)).isoformat(),
        "noise_peak_to_peak_nt": NOISE_PP, "note": "observatory, 5-minute windows"})
    assert older.status_code == newest.status_code == 201, newest.text
    system = client.post("/api/v1/coil-systems", headers=auth_headers,
                         json=coil_system_body(name=f"PTB-like {secrets.token_hex(3)}",
                                               site_id=site["id"]))
    assert system.status_code == 201, system.text
    shunt = instrument(client, auth_headers, "shunt", "Tinsley", "1682A")
    certificate = client.post(f"/api/v1/instruments/{shunt['id']}/certificates",
                              headers=auth_headers, json={
        "issuer": "PTB", "certificate_number": f"PTB-R-{secrets.token_hex(3)}",
        "calibration_date": str(TODAY - timedelta(days=10)),
        "values": [{"quantity": "resistance", "value": R_SHUNT, "unit": "Ω",
                    "expanded_uncertainty": SHUNT_U, "coverage_factor": 2}]})
    assert certificate.status_code == 201, certificate.text
    return {
        "site": site, "survey": newest.json(), "system": system.json(),
        "gsm19": instrument(client, auth_headers, "overhauser", "GEM Systems", "GSM-19",
                            GSM19),
        "dmm": instrument(client, auth_headers, "voltmeter", "Agilent", "34401A", DMM_34401A),
        "dvm": instrument(client, auth_headers, "voltmeter", "Agilent", "3458A", DVM_3458A),
        "source": instrument(client, auth_headers, "current_source", "ADCMT", "6243"),
        "shunt": shunt, "certificate": certificate.json(),
    }


def start_run(client, headers, system, instruments, **changes) -> dict:
    body = {"coil_system_id": system["id"], "axis": "X", "current_a": 0.5, "repetitions": 2,
            "dwell_s": 5, "dead_band_s": 1, "instrument_ids": [i["id"] for i in instruments]}
    started = client.post("/api/v1/runs", headers=headers, json=body | changes)
    assert started.status_code == 201, started.text
    return started.json()


def post(client, url, headers, body):
    """POST JSON as a client may send it: NaN and Infinity included (Python's json does)."""
    return client.post(url, headers=headers | {"Content-Type": "application/json"},
                       content=json.dumps(body))


def budget_of(client, headers, run_id) -> dict:
    response = client.get(f"/api/v1/runs/{run_id}/budget", headers=headers)
    assert response.status_code == 200, response.text
    return response.json()


def rows_by_key(budget: dict) -> dict[str, dict]:
    return {row["key"]: row for row in budget["rows"]}


def imported_run(session, system: dict, instrument_ids=(), *, seed=11, repetitions=10) -> int:
    """The PTB-like record (GSM-19 log + 3458A log over R1) imported as an acquired run of
    ``system`` with ``instrument_ids`` bound; nothing is queued."""
    from gausslab.auth.models import User
    from gausslab.lab.models import Instrument
    from gausslab.runs.records import import_coil_constant_run
    from gausslab.runs.schemas import RecordImportForm

    seq = ptb_sequence(repetitions=repetitions, seed=seed, t0=T0)
    t_volt = np.arange(0.05, seq["t"][-1] + 1, 0.5)
    volts = seq["current"](t_volt) * R_SHUNT + seq["rng"].normal(0, 1e-6, len(t_volt))
    files = [("gsm19.sec", iaga_text(T0, seq["t"], seq["field"]).encode()),
             ("3458a.csv", voltmeter_csv(T0, t_volt, volts).encode())]
    operator = User(email=f"budget-{secrets.token_hex(4)}@lab.example", password_hash="-",
                    role="technician")
    session.add(operator)
    form = RecordImportForm(coil_system_id=system["id"], axis="X", current_a=CURRENT,
                            shunt_ohm=R_SHUNT, max_gap_s=0.3, dead_band_s=3,
                            drift_limit_nt=20)
    run = import_coil_constant_run(session, files, form, operator=operator)
    run.instruments = [session.get(Instrument, i) for i in instrument_ids]
    session.commit()
    return run.id


def solve(session, run_id):
    from gausslab.db import session_factory
    from gausslab.runs.models import Run
    from gausslab.runs.solving import solve as solve_run

    state = solve_run(session_factory(), run_id)
    session.expire_all()
    run = session.get(Run, run_id)
    assert run.state == state == "solved", run.error
    return run


def gum_of(details: dict, *, voltmeter, magnetometer_nt, stability_nt, shunt=None):
    """The GUM budget of the science library's own coil_constant_model at the readings the
    solve reports, with the instruments given directly (not through the budget rows)."""
    from gausslab.science.coil_constant import coil_constant_model
    from gausslab.science.gum import evaluate_budget
    from gausslab.science.measurement import Magnetometer, Shunt

    r = details["budget"]["readings"]
    shunt = shunt or Shunt(1.0, 0.0)
    return evaluate_budget(model=coil_constant_model(
        voltage1_v=r["current1_a"] * shunt.resistance_ohm,
        voltage2_v=r["current2_a"] * shunt.resistance_ohm, shunt=shunt, voltmeter=voltmeter,
        field1_nt=r["field1_nt"], field2_nt=r["field2_nt"], ambient_nt=r["ambient_nt"],
        magnetometer=Magnetometer(magnetometer_nt, stability_nt),
        repeatability_nt_per_a=details["type_a"]["standard_uncertainty"],
        repeatability_dof=details["type_a"]["degrees_of_freedom"]))


# --- templates -------------------------------------------------------------------------------


def test_the_built_in_templates_are_version_1_of_each_procedure(client, auth_headers):
    from gausslab.budgets.schemas import BudgetRow
    from gausslab.budgets.service import check_rows
    from gausslab.runs.models import Procedure

    page = client.get("/api/v1/budget-templates", headers=auth_headers,
                      params={"all_versions": True, "limit": 500})
    assert page.status_code == 200, page.text
    firsts = {t["procedure"]: t for t in page.json()["items"] if t["version"] == 1}
    assert set(firsts) == set(KEYS)
    for procedure, template in firsts.items():
        assert [r["key"] for r in template["rows"]] == KEYS[procedure]
        assert template["created_by_email"] is None
        assert all(r["note"] for r in template["rows"])
        # valid by the same checks as a reviewer's version
        check_rows(Procedure(procedure), [BudgetRow(**r) for r in template["rows"]],
                   template=True)
        one = client.get(f"/api/v1/budget-templates/{template['id']}", headers=auth_headers)
        assert one.json() == template
    rows = {r["key"]: r for r in firsts["coil_constant"]["rows"]}
    assert rows["repeatability"]["source"] == "type A (solve)"
    assert rows["shunt"]["source"] == "certificate:shunt" and rows["shunt"]["value"] == 1.0
    assert rows["ambient_stability"]["source"] == "site"
    assert rows["voltmeter"]["accuracy"][0] == {
        "kind": "ppm_of_reading", "ppm": 8.0, "distribution": "rectangular",
        "coverage_factor": 2.0, "note": ""}
    # Reading them again stores nothing new; the filter by procedure.
    again = client.get("/api/v1/budget-templates", headers=auth_headers,
                       params={"procedure": "orthogonality", "all_versions": True})
    assert [t["id"] for t in again.json()["items"] if t["version"] == 1] == \
        [firsts["orthogonality"]["id"]]
    assert client.get("/api/v1/budget-templates/2147480000",
                      headers=auth_headers).status_code == 404


def test_two_first_reads_at_once_store_one_version_1(db_session):
    """Two requests resolving a run's budget at the same moment: the unique (run, version)
    decides, the loser reads the winner's (as the built-in templates' first read)."""
    from gausslab.auth.models import User
    from gausslab.budgets import service
    from gausslab.budgets.models import RunBudget
    from gausslab.db import session_factory
    from gausslab.lab.models import CoilAxis, CoilSystem
    from gausslab.runs.models import Run

    user = User(email=f"race-{secrets.token_hex(4)}@lab.example", password_hash="-",
                role="technician")
    coil = CoilSystem(name=f"race {secrets.token_hex(4)}", kind="helmholtz", axes=[
        CoilAxis(name="X", orientation="N-S", approx_constant_nt_per_a=46_500,
                 resistance_ohm=13.3, max_current_a=1.2)])
    run = Run(procedure="coil_constant", coil_system=coil, axis=coil.axes[0], operator=user,
              station="none", parameters={"current_a": 0.5, "axes": ["X"]})
    db_session.add(run)
    db_session.commit()
    barrier, got, errors = threading.Barrier(2), [], []

    def first_read():
        try:
            with session_factory()() as session:
                mine = session.get(Run, run.id)
                barrier.wait()
                budget = service.run_budget(session, mine, actor=None)
                got.append(budget.id)
                threading.Event().wait(0.2)  # hold the transaction open a moment
                session.commit()
        except Exception as exc:  # noqa: BLE001 (asserted in the main thread)
            errors.append(exc)

    threads = [threading.Thread(target=first_read) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    stored = db_session.query(RunBudget).filter(RunBudget.run_id == run.id).all()
    assert len(stored) == 1 and got == [stored[0].id] * 2


def test_a_reviewer_stores_a_new_template_version(client, auth_headers, reviewer, db_session):
    newest = client.get("/api/v1/budget-templates", headers=auth_headers,
                        params={"procedure": "ambient_survey"}).json()["items"]
    assert len(newest) == 1
    current = newest[0]
    rows = [dict(r) for r in current["rows"]]
    rows[1] |= {"half_width": 0.05, "note": "GSM-19 resolution 0.1 nT"}
    body = {"procedure": "ambient_survey", "name": "Ambient survey (coarse resolution)",
            "rows": rows, "note": "a 0.1 nT display", "based_on_version": current["version"]}
    created = client.post("/api/v1/budget-templates", headers=reviewer, json=body)
    assert created.status_code == 201, created.text
    new = created.json()
    assert new["version"] == current["version"] + 1
    assert new["rows"][1]["half_width"] == 0.05 and new["created_by_email"].startswith("reviewer")
    listed = client.get("/api/v1/budget-templates", headers=auth_headers,
                        params={"procedure": "ambient_survey"}).json()["items"]
    assert [t["id"] for t in listed] == [new["id"]]  # the newest only, by default
    # From a stale copy: refused, not merged.
    stale = client.post("/api/v1/budget-templates", headers=reviewer, json=body)
    assert stale.status_code == 409
    assert stale.json()["detail"].startswith("version: the ambient_survey budget template is at "
                                             f"version {new['version']}")
    # A technician may not define templates.
    assert client.post("/api/v1/budget-templates", headers=auth_headers,
                       json=body | {"based_on_version": new["version"]}).status_code == 403
    events = client.get("/api/v1/audit", headers=auth_headers, params={
        "entity": "budget_templates", "entity_id": new["id"]}).json()["items"]
    assert [e["action"] for e in events] == ["create"]
    assert events[0]["changes"]["rows"] == {"resolution": {
        "half_width": {"before": 0.005, "after": 0.05},
        "note": {"before": current["rows"][1]["note"], "after": "GSM-19 resolution 0.1 nT"}}}

    # A run created now resolves its budget from the new version.
    from gausslab.auth.models import User
    from gausslab.lab.models import CoilAxis, CoilSystem
    from gausslab.runs.models import Run

    coil = CoilSystem(name=f"survey {secrets.token_hex(4)}", kind="helmholtz", axes=[
        CoilAxis(name="X", orientation="N-S", approx_constant_nt_per_a=46_500,
                 resistance_ohm=13.3, max_current_a=1.2)])
    run = Run(procedure="ambient_survey", coil_system=coil,
              operator=User(email=f"s-{secrets.token_hex(4)}@lab.example", password_hash="-",
                            role="technician"), station="none", parameters={})
    db_session.add(run)
    db_session.commit()
    budget = budget_of(client, auth_headers, run.id)
    assert budget["template_id"] == new["id"] and budget["template_version"] == new["version"]
    assert rows_by_key(budget)["resolution"]["half_width"] == 0.05


def _template_rows(client, headers, procedure="coil_constant") -> tuple[dict, list[dict]]:
    template = client.get("/api/v1/budget-templates", headers=headers,
                          params={"procedure": procedure}).json()["items"][0]
    return template, [dict(r) for r in template["rows"]]


@pytest.mark.parametrize(("change", "message"), [
    (lambda rows: rows.append(rows[0] | {"key": "thermometer"}),
     ("rows.6.key: 'thermometer' is not a row of the coil_constant budget; its rows are "
      "voltmeter, shunt, current, magnetometer, ambient_stability, repeatability")),
    (lambda rows: rows.append(dict(rows[3])),
     "rows.6.key: 'magnetometer' is given twice"),
    (lambda rows: rows.pop(4),
     ("rows: the coil_constant template has the rows {ambient_stability, current, "
      "magnetometer, repeatability, shunt, voltmeter}; missing ambient_stability")),
    (lambda rows: rows[3].update(half_width=-0.1),
     "rows.3.half_width: Input should be greater than or equal to 0"),
    (lambda rows: rows[3].update(half_width=math.inf),
     "rows.3.half_width: Input should be a finite number"),
    (lambda rows: rows[3].update(distribution="normal"),
     ("rows.3.distribution: a half-width bounds a rectangular, triangular or arcsine "
      "distribution")),
    (lambda rows: rows[3].update(distribution="gaussian"),
     "rows.3.distribution: Input should be"),
    (lambda rows: rows[1].update(distribution="rectangular"),
     ("rows.1.distribution: an expanded uncertainty with its coverage factor states a normal "
      "distribution, not rectangular")),
    (lambda rows: rows[3].update(half_width=None),
     "rows.3: the magnetometer row states no uncertainty"),
    (lambda rows: rows[3].update(standard_uncertainty=0.05),
     ("rows.3: give one of half_width, standard_uncertainty, expanded_uncertainty or "
      "accuracy, not half_width and standard_uncertainty")),
    (lambda rows: rows[1].update(value=None),
     "rows.1.value: the shunt row needs its estimate: the shunt resistance in Ω"),
    (lambda rows: rows[1].update(value=0),
     "rows.1.value: the shunt resistance must be > 0 Ω"),
    (lambda rows: rows[5].update(standard_uncertainty=0.2),
     "rows.5: the repeatability row is computed by the solve (type A)"),
    (lambda rows: rows[3].update(unit="µT"),
     "rows.3.unit: the magnetometer row is in nT, not"),
    (lambda rows: rows[0].update(accuracy=[{"kind": "absolute", "value": 1, "unit": "A"}]),
     "rows.0.accuracy: an accuracy term in 'A' does not apply to a reading in 'V'"),
    (lambda rows: rows[4].update(source="instrument:overhauser"),
     "rows.4.source: the ambient_stability row is resolved from 'site' or taken as entered"),
])
def test_bad_template_rows_are_422_naming_the_row(client, auth_headers, reviewer, change,
                                                  message):
    template, rows = _template_rows(client, auth_headers)
    change(rows)
    response = post(client, "/api/v1/budget-templates", reviewer, {
        "procedure": "coil_constant", "name": "bad", "rows": rows,
        "based_on_version": template["version"]})
    assert response.status_code == 422, response.text
    assert message in response.json()["detail"]


# --- a run's budget: resolution and edits ----------------------------------------------------


def test_the_run_budget_is_resolved_from_the_instruments_certificate_and_site(
        client, auth_headers, lab):
    from gausslab.budgets.service import scale

    run = start_run(client, auth_headers, lab["system"],
                    [lab["gsm19"], lab["dmm"], lab["shunt"], lab["source"]])
    try:
        budget = budget_of(client, auth_headers, run["id"])
        assert budget["version"] == 1 and budget["editable"] is True
        assert budget["created_by_email"].startswith("technician")
        template, _ = _template_rows(client, auth_headers)
        assert budget["template_version"] == template["version"]
        rows = rows_by_key(budget)
        # voltmeter and shunt bound: the current is measured over the shunt, not read back
        assert list(rows) == ["voltmeter", "shunt", "magnetometer", "ambient_stability",
                              "repeatability"]

        gsm = rows["magnetometer"]
        label = f"GEM Systems GSM-19 {lab['gsm19']['serial']}"
        assert gsm["source"] == "instrument:overhauser" and gsm["distribution"] == "rectangular"
        assert gsm["note"] == f"{label} accuracy ±0.1 nT"
        assert scale(gsm, reading=50_000.0) == pytest.approx(0.1, rel=1e-15)  # half-width

        dmm = rows["voltmeter"]
        assert dmm["source"] == "instrument:voltmeter" and dmm["accuracy"][1]["range"] == 10
        volts = 0.5 * R_SHUNT  # the planned current over the certificate's R
        by_hand = 35e-6 * volts + 5e-6 * 10  # ±(35 ppm of reading + 5 ppm of 10 V range)
        assert scale(dmm, reading=volts) == pytest.approx(by_hand, rel=1e-12)
        assert scale(dmm, reading=-volts) == pytest.approx(by_hand, rel=1e-12)
        assert dmm["note"].startswith(
            f"Agilent 34401A {lab['dmm']['serial']} accuracy ±(35 ppm of reading + 5 ppm of "
            f"10 V range): ±{by_hand:.6g} V at {volts:.6g} V")

        shunt = rows["shunt"]
        number = lab["certificate"]["certificate_number"]
        assert (shunt["value"], shunt["expanded_uncertainty"], shunt["coverage_factor"],
                shunt["distribution"], shunt["source"]) == (
            R_SHUNT, SHUNT_U, 2.0, "normal", "certificate:shunt")
        assert f"certificate {number} of PTB" in shunt["note"]
        assert scale(shunt, reading=R_SHUNT) == SHUNT_U / 2  # u = U/k

        ambient = rows["ambient_stability"]  # half the newest survey's peak-to-peak
        assert (ambient["half_width"], ambient["source"]) == (NOISE_PP / 2, "site")
        survey_day = lab["survey"]["measured_at"][:10]
        assert ambient["note"] == (f"site {lab['site']['name']!r}, survey of {survey_day} "
                                   f"(entered): largest 5-minute peak-to-peak 4 nT → ±2 nT")
        assert rows["repeatability"]["source"] == "type A (solve)"
        assert all(r["note"] for r in budget["rows"])

        # Reading it again resolves nothing new.
        assert budget_of(client, auth_headers, run["id"]) == budget
    finally:  # leave nothing queued for a station worker
        client.post(f"/api/v1/runs/{run['id']}/abort", headers=auth_headers)


def test_without_instruments_the_template_defaults_say_why(client, auth_headers, db_session):
    system = client.post("/api/v1/coil-systems", headers=auth_headers,
                         json=coil_system_body()).json()
    run = start_run(client, auth_headers, system, [])
    try:
        rows = rows_by_key(budget_of(client, auth_headers, run["id"]))
        # no voltmeter and shunt: the current source's readback
        assert list(rows) == ["current", "magnetometer", "ambient_stability", "repeatability"]
        assert rows["current"]["source"] == "entered"
        assert rows["current"]["note"].startswith(
            "template default: no current source bound to the run")
        assert "no voltmeter and no shunt bound to the run: the current is the source's " \
               "readback" in rows["current"]["note"]
        assert rows["magnetometer"]["note"].startswith(
            "template default: no overhauser bound to the run")
        assert rows["ambient_stability"]["note"].startswith(
            f"template default: coil system {system['name']!r} has no site")
        assert rows["ambient_stability"]["half_width"] == 1.0
    finally:
        client.post(f"/api/v1/runs/{run['id']}/abort", headers=auth_headers)


def test_an_edit_is_version_2_a_stale_one_409_and_bad_rows_422(client, auth_headers, lab):
    # long enough (2.5 h of station time) that a station worker, when one runs in this
    # session, cannot acquire and solve it before the edits: its budget stays editable
    run = start_run(client, auth_headers, lab["system"],
                    [lab["gsm19"], lab["dvm"], lab["shunt"]], repetitions=50, dwell_s=60)
    url = f"/api/v1/runs/{run['id']}/budget"
    try:
        first = budget_of(client, auth_headers, run["id"])
        rows = [dict(r) for r in first["rows"]]
        rows[3] |= {"half_width": 0.5}  # ambient stability: a quieter night than surveyed
        edited = client.post(url, headers=auth_headers,
                             json={"version": 1, "rows": rows, "note": "night"})
        assert edited.status_code == 201, edited.text
        v2 = edited.json()
        assert (v2["version"], v2["note"], v2["editable"]) == (2, "night", True)
        changed, kept = rows_by_key(v2)["ambient_stability"], rows_by_key(v2)["magnetometer"]
        assert changed["half_width"] == 0.5 and changed["source"] == "entered"
        assert changed["note"].startswith("entered by technician") and "version 2" in \
            changed["note"]
        assert kept == rows_by_key(first)["magnetometer"]  # unchanged: its source stays
        assert budget_of(client, auth_headers, run["id"])["id"] == v2["id"]

        stale = client.post(url, headers=auth_headers, json={"version": 1, "rows": rows})
        assert stale.status_code == 409
        assert stale.json()["detail"].startswith(
            f"version: the budget of run {run['id']} is at version 2 since you read version 1")

        # The current measured by the source's readback instead: a row set of its own.
        readback = [r for r in rows if r["key"] not in ("voltmeter", "shunt")]
        readback.insert(0, {"key": "current", "distribution": "rectangular",
                            "accuracy": [{"kind": "ppm_of_reading", "ppm": 500}]})
        both = [*rows, readback[0]]
        for bad, message in [
            (readback[1:], f"rows: the coil_constant budget of run {run['id']} has the rows "),
            (both, "current not used here"),
            ([*rows[:3], rows[3] | {"half_width": math.nan}, rows[4]],
             "rows.3.half_width: Input should be a finite number"),
            ([*rows[:3], rows[3] | {"key": "wind"}, rows[4]], "rows.3.key: 'wind' is not a row"),
            ([rows[0], rows[1] | {"value": None}, *rows[2:]], "rows.1.value: the shunt row"),
            ([*rows[:4], rows[4] | {"half_width": 1.0}],
             "rows.4: the repeatability row is computed by the solve"),
        ]:
            response = post(client, url, auth_headers, {"version": 2, "rows": bad})
            assert response.status_code == 422, response.text
            assert message in response.json()["detail"], response.json()["detail"]
        switched = client.post(url, headers=auth_headers, json={"version": 2, "rows": readback})
        assert switched.status_code == 201, switched.text
        assert rows_by_key(switched.json())["current"]["source"] == "entered"

        versions = client.get(f"{url}/versions", headers=auth_headers).json()
        assert [v["version"] for v in versions["items"]] == [1, 2, 3] and versions["total"] == 3
        events = client.get("/api/v1/audit", headers=auth_headers, params={
            "entity": "run_budgets", "entity_id": v2["id"]}).json()["items"]
        assert events[0]["changes"]["rows"] == {"ambient_stability": {
            "half_width": {"before": 2.0, "after": 0.5},
            "source": {"before": "site", "after": "entered"},
            "note": {"before": rows_by_key(first)["ambient_stability"]["note"],
                     "after": changed["note"]}}}
        assert events[0]["changes"]["based_on_version"] == 1
        auditor = bearer(client, *make_user("auditor"))
        assert client.post(url, headers=auditor,
                           json={"version": 3, "rows": readback}).status_code == 403
    finally:
        client.post(f"/api/v1/runs/{run['id']}/abort", headers=auth_headers)
    aborted = client.post(url, headers=auth_headers, json={"version": 3, "rows": readback})
    assert aborted.status_code == 409
    assert "is aborted and will not be solved; its budget is fixed" in aborted.json()["detail"]


def stored_run(session, procedure: str, system: dict, parameters: dict) -> int:
    """A draft run of ``system`` stored directly (nothing is queued)."""
    from gausslab.auth.models import User
    from gausslab.lab.models import CoilSystem
    from gausslab.runs.models import Run

    run = Run(procedure=procedure, coil_system=session.get(CoilSystem, system["id"]),
              operator=User(email=f"o-{secrets.token_hex(4)}@lab.example", password_hash="-",
                            role="technician"), station="none", parameters=parameters)
    session.add(run)
    session.commit()
    return run.id


def test_other_procedures_resolve_the_coil_parameters_in_force(client, auth_headers, reviewer,
                                                                lab, db_session):
    system = client.post("/api/v1/coil-systems", headers=auth_headers,
                         json=coil_system_body(site_id=lab["site"]["id"])).json()
    calibrated = client.post(f"/api/v1/coil-systems/{system['id']}/parameter-sets",
                             headers=reviewer, json={
        "constants": {"X": {"value": 46_498.06, "standard_uncertainty": 0.35}},
        "angles": {"XY": {"value": 89.988, "standard_uncertainty": 0.0012}}})
    assert calibrated.status_code == 201, calibrated.text
    pair = stored_run(db_session, "orthogonality", system,
                      {"axes": ["X", "Y"], "current_a": [0.5, 0.5]})
    budget = budget_of(client, auth_headers, pair)
    rows = rows_by_key(budget)
    # only the constants of the run's two axes
    assert list(rows) == ["current", "magnetometer", "ambient_stability", "constant_X",
                          "constant_Y", "repeatability"]
    x, y = rows["constant_X"], rows["constant_Y"]
    assert (x["value"], x["standard_uncertainty"], x["source"]) == (46_498.06, 0.35,
                                                                    "parameters")
    assert x["note"].startswith(f"parameter set version 1 of {system['name']!r}")
    assert (y["value"], y["standard_uncertainty"], y["source"]) == (48_100, 5.0, "entered")
    assert y["note"].startswith("template default: parameter set version 1 has no constant_Y; "
                                "value: the approximate constant of axis Y")
    assert rows["ambient_stability"]["half_width"] == NOISE_PP / 2
    assert rows["repeatability"]["unit"] == "deg"

    # A magnetometer calibration: the angles too (90° where none is calibrated).
    tri = client.post("/api/v1/coil-systems", headers=auth_headers, json=coil_system_body(
        axes=[{"name": a, "orientation": "-", "approx_constant_nt_per_a": 46500,
               "resistance_ohm": 12, "max_current_a": 1.0} for a in "XYZ"])).json()
    rows = rows_by_key(budget_of(client, auth_headers, stored_run(
        db_session, "magnetometer", tri, {"axes": ["X", "Y", "Z"]})))
    assert list(rows) == KEYS["magnetometer"]
    assert (rows["angle_XZ"]["value"], rows["angle_XZ"]["source"]) == (90.0, "entered")
    assert rows["angle_XZ"]["note"].startswith(
        f"template default: coil system {tri['name']!r} has no calibrated parameter set")

    # An edit keeps the server's word on sources: a changed value is entered, whatever the
    # client calls it; an unchanged row keeps its source.
    edited = [dict(r) for r in budget["rows"]]
    edited[3] |= {"standard_uncertainty": 0.5, "source": "parameters"}
    edited[4] |= {"source": "certificate:shunt"}
    v2 = client.post(f"/api/v1/runs/{pair}/budget", headers=auth_headers,
                     json={"version": 1, "rows": edited})
    assert v2.status_code == 201, v2.text
    rows = rows_by_key(v2.json())
    assert (rows["constant_X"]["source"], rows["constant_Y"]["source"]) == ("entered",
                                                                            "entered")
    assert rows["constant_Y"]["note"] == y["note"]
    assert rows["magnetometer"]["source"] == "entered"  # it was a template default too
    # Without a budget read first, an edit has no version to name.
    fresh = stored_run(db_session, "ambient_survey", system, {})
    unread = client.post(f"/api/v1/runs/{fresh}/budget", headers=auth_headers,
                         json={"version": 1, "rows": edited})
    assert unread.status_code == 409
    assert unread.json()["detail"] == (f"version: run {fresh} has no budget yet; read it "
                                       f"(GET /runs/{fresh}/budget) and edit that version")


def test_unknown_run_is_404(client, auth_headers):
    for path in ("budget", "budget/versions"):
        response = client.get(f"/api/v1/runs/2147480000/{path}", headers=auth_headers)
        assert response.status_code == 404
        assert response.json() == {"detail": "run 2147480000 does not exist"}


# --- the coil-constant solve ---------------------------------------------------------------


def test_the_solve_uses_the_newest_budget_as_gum_says(client, auth_headers, lab, db_session):
    from gausslab.science.gum import certificate_coverage_factor
    from gausslab.science.measurement import Shunt, Voltmeter

    bound = [lab["gsm19"]["id"], lab["dvm"]["id"], lab["shunt"]["id"]]
    as_resolved = imported_run(db_session, lab["system"], bound)
    edited = imported_run(db_session, lab["system"], bound)  # the same record
    budget = budget_of(client, auth_headers, edited)
    rows = [dict(r) for r in budget["rows"]]
    assert rows[3]["key"] == "ambient_stability" and rows[3]["half_width"] == 2.0
    rows[3]["half_width"] = 0.5
    v2 = client.post(f"/api/v1/runs/{edited}/budget", headers=auth_headers,
                     json={"version": 1, "rows": rows})
    assert v2.status_code == 201, v2.text

    shunt = Shunt(R_SHUNT, SHUNT_U, 2.0)
    dvm = Voltmeter(range_v=1.0, gain_ppm=8, range_ppm=0.3)
    results = {}
    for run_id, stability in ((as_resolved, 2.0), (edited, 0.5)):
        run = solve(db_session, run_id)
        result, details = run.result, run.result.details
        # Nobody read the first run's budget: the solve resolved version 1 itself.
        from gausslab.budgets.models import RunBudget

        used = db_session.get(RunBudget, result.budget_id)
        assert (used.version, used.run_id) == ((2, edited) if run_id == edited else (1, run_id))
        assert used.created_by_id is None or run_id == edited
        assert details["budget"]["version"] == used.version
        assert details["budget"]["current_measured"].startswith("voltmeter over the shunt")

        expected = gum_of(details, voltmeter=dvm, magnetometer_nt=0.1, stability_nt=stability,
                          shunt=shunt)
        assert result.standard_uncertainty == pytest.approx(
            expected.combined_standard_uncertainty, rel=1e-9)
        assert details["degrees_of_freedom"] == pytest.approx(
            expected.effective_degrees_of_freedom, rel=1e-9)
        coverage = certificate_coverage_factor(
            degrees_of_freedom=expected.effective_degrees_of_freedom)
        assert result.coverage_factor == coverage.k
        assert result.expanded_uncertainty == pytest.approx(coverage.k * expected
                                                            .combined_standard_uncertainty)
        # the value is still the mean of the repetitions; u at least the type A part
        assert result.value == pytest.approx(np.nanmean(details["per_repetition_nt_per_a"]))
        assert result.value == pytest.approx(S_X, abs=0.05)
        type_a = details["type_a"]["standard_uncertainty"]
        assert type_a == details["std_error_effective_nt_per_a"] > 0
        assert result.standard_uncertainty >= type_a
        table = {r["key"]: r for r in details["budget"]["rows"]}
        assert table["repeatability"]["contribution"] == pytest.approx(type_a)
        assert sum(r["share"] for r in table.values()) == pytest.approx(1.0)
        assert table["ambient_stability"]["inputs"] == ["B1", "B2", "B_E"]
        assert table["magnetometer"]["sensitivity"] is not None
        inputs = {i["name"]: i for i in details["budget"]["inputs"]}
        volts = details["budget"]["readings"]["current1_a"] * R_SHUNT  # V = I·R
        assert inputs["V1"]["estimate"] == pytest.approx(volts)
        assert inputs["V1"]["scale"] == pytest.approx(dvm.half_width_v(volts), rel=1e-12)
        assert inputs["B_offset"]["scale"] == pytest.approx(0.1)
        results[run_id] = result
    # The quieter ambient of version 2 gives the smaller u, as GUM says.
    assert results[edited].standard_uncertainty < results[as_resolved].standard_uncertainty

    # Solved: the budget is fixed.
    fixed = client.post(f"/api/v1/runs/{edited}/budget", headers=auth_headers,
                        json={"version": 2, "rows": rows})
    assert fixed.status_code == 409
    assert fixed.json()["detail"].startswith("the run is solved; its budget is fixed")
    assert budget_of(client, auth_headers, edited)["editable"] is False
    served = client.get(f"/api/v1/runs/{edited}", headers=auth_headers).json()["result"]
    assert served["budget_id"] == results[edited].budget_id


def test_monte_carlo_agrees_with_gum_for_the_demo_case(client, auth_headers, lab, db_session):
    """GSM-19, 3458A over the PTB shunt, ±2 nT ambient (thesis Table 13/14 conditions)."""
    run = solve(db_session, imported_run(db_session, lab["system"], [
        lab["gsm19"]["id"], lab["dvm"]["id"], lab["shunt"]["id"]], seed=5))
    result, details = run.result, run.result.details
    mc = details["monte_carlo"]
    assert (mc["trials"], mc["failed_trials"]) == (200_000, 0)
    assert mc["seed"] == 20_261_214
    low, high = mc["interval_95"]
    assert low < result.value < high
    short_low, short_high = mc["shortest_interval_95"]
    assert short_low < result.value < short_high
    assert mc["gum_validated"] is details["gum_validated"] is True
    check = mc["validation"]
    assert check["d_low"] <= check["tolerance"] and check["d_high"] <= check["tolerance"]
    assert mc["standard_uncertainty"] == pytest.approx(result.standard_uncertainty, rel=0.02)
    assert abs(mc["mean"] - result.value) < 0.05 * result.standard_uncertainty
    assert len(mc["histogram"]["counts"]) == 60 and len(mc["histogram"]["edges"]) == 61
    # the central 99.9 % of the trials, the far tails counted apart; both 95 % intervals in it
    histogram = mc["histogram"]
    assert sum(histogram["counts"]) + histogram["outside"] == 200_000 - mc["failed_trials"]
    assert histogram["outside"] <= 0.001 * 200_000 + 2
    assert histogram["edges"][0] < min(mc["interval_95"][0], mc["shortest_interval_95"][0])
    assert histogram["edges"][-1] > max(mc["interval_95"][1], mc["shortest_interval_95"][1])

    # The same trials as the library's own fixed-M run with that seed.
    from gausslab.runs.solving import coil_constant_budget_model
    from gausslab.science import montecarlo

    model, _, _ = coil_constant_budget_model(
        rows=_budget_rows(db_session, result.budget_id),
        readings=details["budget"]["readings"],
        repeatability_nt_per_a=details["type_a"]["standard_uncertainty"],
        repeatability_dof=details["type_a"]["degrees_of_freedom"])
    library = montecarlo.run(model=model, trials=200_000, seed=mc["seed"])
    assert (library.mean, library.standard_uncertainty) == pytest.approx(
        (mc["mean"], mc["standard_uncertainty"]), rel=1e-12)
    assert list(library.interval) == pytest.approx(mc["interval_95"], rel=1e-12)


def _budget_rows(session, budget_id):
    from gausslab.budgets.models import RunBudget

    return session.get(RunBudget, budget_id).rows


def test_the_readback_current_without_voltmeter_and_shunt(client, auth_headers, lab,
                                                           db_session):
    """No voltmeter and shunt bound: the current source's readback accuracy is the current's
    uncertainty (here the source's own spec, ±(0.05 % of reading + 0.5 mA))."""
    from gausslab.science.measurement import Voltmeter

    spec = [{"kind": "ppm_of_reading", "ppm": 500}, {"kind": "absolute", "value": 0.5,
                                                     "unit": "mA"}]
    source = instrument(client, auth_headers, "current_source", "ADCMT", "6243", spec)
    run_id = imported_run(db_session, lab["system"], [lab["gsm19"]["id"], source["id"]])
    rows = rows_by_key(budget_of(client, auth_headers, run_id))
    assert list(rows) == ["current", "magnetometer", "ambient_stability", "repeatability"]
    assert rows["current"]["source"] == "instrument:current_source"
    assert rows["current"]["note"].startswith(
        f"ADCMT 6243 {source['serial']} accuracy ±(500 ppm of reading + 0.5 mA)")
    run = solve(db_session, run_id)
    details = run.result.details
    assert details["budget"]["current_measured"] == "current source readback"
    # 500 ppm of reading + 0.5 mA is a "voltmeter" over a unit shunt: 500 ppm + 500 ppm of 1 A
    expected = gum_of(details, voltmeter=Voltmeter(range_v=1.0, gain_ppm=500, range_ppm=500),
                      magnetometer_nt=0.1, stability_nt=NOISE_PP / 2)
    assert run.result.standard_uncertainty == pytest.approx(
        expected.combined_standard_uncertainty, rel=1e-9)
    inputs = {i["name"]: i for i in details["budget"]["inputs"]}
    assert inputs["V1"]["unit"] == "A" and inputs["R"]["key"] is None
    assert inputs["R"]["contribution"] == 0.0
    table = {r["key"]: r for r in details["budget"]["rows"]}
    assert table["current"]["share"] > 0.9  # the readback dominates
