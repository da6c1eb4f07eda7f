"""A coil-constant run end to end on real components: API → Redis → Celery worker →
virtual lab over ptys → PostgreSQL → solve → certificate."""

import io
import math

import pytest
from pypdf import PdfReader

from gausslab.certificates.rounding import reported
from gausslab.science.gum import certificate_coverage_factor
from gausslab.sim.world import TRUE_CONSTANTS_NT_PER_A
from tests.helpers import bearer, make_user, wait_for
from tests.workers.runs import all_samples, start_run, wait_finished


def test_run_is_acquired_solved_and_certified(client, auth_headers, demo_system,
                                              celery_worker, virtual_lab):
    run = wait_finished(client, auth_headers, start_run(client, auth_headers, demo_system)["id"])
    assert run["state"] == "solved", run["error"]
    assert run["progress"] == 1.0

    # The closing zero makes 3·6 + 1 steps; with a 3 s cycle and 12 s dwell, ~4 readings each.
    samples = all_samples(client, auth_headers, run["id"])
    fields = [s for s in samples if s["channel"] == "field_nt"]
    assert sorted({s["step"] for s in fields}) == list(range(19))
    assert len(fields) >= 19 * 3
    times = [s["time"] for s in fields]
    assert times == sorted(times)
    currents = [s["value"] for s in samples if s["channel"] == "current_a"]
    assert max(currents) == pytest.approx(0.95, abs=0.01)
    assert min(currents) == pytest.approx(-0.95, abs=0.01)

    result = run["result"]
    assert result["unit"] == "nT/A" and result["details"]["n"] == 6
    # The virtual lab's true constant, recovered to its noise (0.05 nT on ~50 µT).
    assert result["value"] == pytest.approx(TRUE_CONSTANTS_NT_PER_A["X"], rel=2e-5)
    # u is the GUM budget: the type A of six repetitions (to the virtual lab's noise) and the
    # type B rows of the run's budget (no instruments bound: the template's defaults, the
    # current source's readback dominating); k from the effective degrees of freedom.
    details = result["details"]
    type_a = details["type_a"]["standard_uncertainty"]
    assert 0 < type_a < 1.0
    assert result["standard_uncertainty"] == pytest.approx(
        details["budget"]["combined_standard_uncertainty"])
    assert result["standard_uncertainty"] > type_a
    k = result["coverage_factor"]
    assert k == certificate_coverage_factor(
        degrees_of_freedom=details["degrees_of_freedom"] or math.inf).k
    assert result["expanded_uncertainty"] == pytest.approx(k * result["standard_uncertainty"])
    assert result["budget_id"] == details["budget"]["budget_id"]
    assert details["monte_carlo"]["trials"] == 200_000

    # The coils are left de-energised.
    source = virtual_lab.current_sources["X"]
    assert source.setpoint_a == 0.0 and source.output_on is False

    # Four eyes: the operator submits, a reviewer approves, a signer issues.
    reviewer, signer = (bearer(client, *make_user(role)) for role in ("reviewer", "signer"))
    submitted = client.post(f"/api/v1/runs/{run['id']}/submit", json={}, headers=auth_headers)
    assert submitted.status_code == 200, submitted.text
    approved = client.post(f"/api/v1/runs/{run['id']}/approve", json={}, headers=reviewer)
    assert approved.status_code == 200, approved.text
    issued = client.post(f"/api/v1/runs/{run['id']}/certificate", headers=signer)
    assert issued.status_code == 200, issued.text
    certificate = issued.json()
    again = client.post(f"/api/v1/runs/{run['id']}/certificate", headers=signer).json()
    assert again == certificate  # issued once
    pdf = client.get(f"/api/v1/certificates/{certificate['id']}/pdf", headers=auth_headers)
    assert pdf.headers["content-type"] == "application/pdf"
    text = "".join(page.extract_text() for page in PdfReader(io.BytesIO(pdf.content)).pages)
    assert certificate["number"] in text and f"k = {k:.2f}" in text
    value, expanded = reported(result["value"], result["expanded_uncertainty"], "nT/A")
    assert f"{value} ± {expanded}" in text  # rounded at U's second digit (GUM 7.2.6)


def test_device_failure_keeps_samples_and_de_energises(client, auth_headers, demo_system,
                                                       celery_worker, virtual_lab):
    run = start_run(client, auth_headers, demo_system, repetitions=20, dwell_s=20)

    def some_samples():
        return len(all_samples(client, auth_headers, run["id"])) > 30

    wait_for(some_samples, timeout=30, what="the run to record samples")
    virtual_lab.inject_fault("magnetometer", "silent")
    try:
        failed = wait_finished(client, auth_headers, run["id"])
    finally:
        virtual_lab.clear_fault("magnetometer")
    assert failed["state"] == "failed"
    assert "GSM-19" in failed["error"]
    assert failed["result"] is None
    assert len(all_samples(client, auth_headers, run["id"])) > 30  # the data is kept
    source = virtual_lab.current_sources["X"]
    assert source.setpoint_a == 0.0 and source.output_on is False


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"coil_system_id": 999_999}, "coil system 999999 does not exist"),
        ({"current_a": 1.5}, "above the maximum current of axis X (1.2 A)"),
        ({"axis": "W"}, "has no axis 'W'"),
        ({"current_a": None}, "current_a"),
        ({"repetitions": 1}, "repetitions: Input should be greater than or equal to 2"),
    ],
)
def test_bad_run_requests_are_422(client, auth_headers, demo_system, changes, message):
    body = {"coil_system_id": demo_system["id"], "axis": "X", "current_a": 0.5} | changes
    body = {k: v for k, v in body.items() if v is not None}
    response = client.post("/api/v1/runs", json=body, headers=auth_headers)
    assert response.status_code == 422
    assert message in response.json()["detail"]


def test_runs_are_listed_and_unknown_run_is_404(client, auth_headers):
    assert client.get("/api/v1/runs", headers=auth_headers).status_code == 200
    assert client.get("/api/v1/runs/999999", headers=auth_headers).status_code == 404
    assert client.get("/api/v1/runs/999999/samples", headers=auth_headers).status_code == 404


def test_abort_stops_the_run_keeps_data_and_de_energises(client, auth_headers, demo_system,
                                                         celery_worker, virtual_lab):
    run = start_run(client, auth_headers, demo_system, repetitions=20, dwell_s=20)
    wait_for(lambda: len(all_samples(client, auth_headers, run["id"])) > 30, timeout=30,
             what="the run to record samples")
    response = client.post(f"/api/v1/runs/{run['id']}/abort", headers=auth_headers)
    assert response.status_code == 200 and response.json()["abort_requested_at"]
    aborted = wait_finished(client, auth_headers, run["id"])
    assert aborted["state"] == "aborted" and aborted["error"] == "aborted by the operator"
    assert aborted["progress"] < 1.0
    assert len(all_samples(client, auth_headers, run["id"])) > 30
    source = virtual_lab.current_sources["X"]
    assert source.setpoint_a == 0.0 and source.output_on is False

    again = client.post(f"/api/v1/runs/{run['id']}/abort", headers=auth_headers)
    assert again.status_code == 409 and "only a queued, running or paused run" in again.json()["detail"]
