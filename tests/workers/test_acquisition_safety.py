"""Acquisition a lab can leave alone at night: a killed worker, a pause and the interlocks
end in de-energised coils, and the run completes with every planned step recorded once.

Real station workers against real Redis and PostgreSQL, the virtual lab on real ptys."""

import os
import secrets
import signal
import time
from collections import Counter

import pytest

from gausslab.cli import worker_command
from tests.conftest import Process
from tests.helpers import wait_for
from tests.workers.runs import all_samples, start_run, wait_finished
from workers import dispatch

REPETITIONS = 6


def get_json(client, headers, path):
    response = client.get(f"/api/v1{path}", headers=headers)
    assert response.status_code == 200, response.text
    return response.json()


def assert_every_planned_step_once(client, headers, run, repetitions=REPETITIONS):
    """The complete steps are the plan, in order, each once; their samples are unique."""
    steps = get_json(client, headers, f"/runs/{run['id']}/steps")
    complete = [s for s in steps if s["status"] == "complete"]
    current = run["parameters"]["current_a"]
    planned = [(r, sign * current) for r in range(repetitions) for sign in (0.0, 1.0, -1.0)]
    planned.append((repetitions - 1, 0.0))
    assert [(s["repetition"], s["commanded_current_a"]) for s in complete] == planned
    assert all(s["status"] in ("complete", "abandoned") for s in steps)
    used = {s["index"] for s in complete}
    samples = [x for x in all_samples(client, headers, run["id"]) if x["step"] in used]
    per_channel_time = Counter((x["channel"], x["time"]) for x in samples)
    assert max(per_channel_time.values()) == 1, "a reading was stored twice"
    for step in complete:  # none missing: every complete step has its readings
        assert any(x["step"] == step["index"] and x["channel"] == "field_nt" for x in samples)
    return steps


def start_station_worker(station: str) -> Process:
    env = os.environ | {"GAUSSLAB_STATION_NAME": station}
    return Process(worker_command(f"station.{station}", concurrency=1), ready="ready.", env=env)


def queue_run(db_session, demo_system, station: str, **changes):
    """A run on a station of its own, so that killing its worker disturbs no other test."""
    from gausslab.auth.models import User
    from gausslab.runs import service
    from gausslab.runs.schemas import CoilConstantRunCreate

    operator = db_session.query(User).filter_by(role="technician").first()
    body = {"coil_system_id": demo_system["id"], "axis": "Z", "current_a": 0.6,
            "repetitions": REPETITIONS, "dwell_s": 20} | changes
    run = service.create_run(
        db_session, CoilConstantRunCreate(**body), operator=operator, station=station
    )
    db_session.commit()
    dispatch.acquire(run.id, station=station)
    return run.id


def wait_energised(source):
    wait_for(lambda: source.setpoint_a != 0.0, timeout=10, interval=0.002,
             what="an excitation step")


@pytest.mark.parametrize("killed", ["acquiring process", "whole worker"])
def test_killed_worker_de_energises_and_the_run_resumes_complete(
    killed, db_session, demo_system, client, auth_headers, celery_worker, virtual_lab
):
    station = f"crash-{secrets.token_hex(3)}"
    run_id = queue_run(db_session, demo_system, station)
    worker = start_station_worker(station)
    source = virtual_lab.current_sources["Z"]
    try:
        wait_for(lambda: len(all_samples(client, auth_headers, run_id)) > 30, timeout=30,
                 what="the run to record samples")
        wait_energised(source)
        acquiring_pid = int(get_json(client, auth_headers, f"/runs/{run_id}")["worker"]
                            .rsplit(":", 1)[1])
        killed_at = time.monotonic()
        if killed == "acquiring process":
            os.kill(acquiring_pid, signal.SIGKILL)  # the worker's main process lives on
        else:
            worker.signal(signal.SIGKILL)
            worker.popen.wait()
            wait_for(lambda: not os.path.exists(f"/proc/{acquiring_pid}"), timeout=10,
                     what="the pool process to die with its parent")
            assert source.output_on  # nobody is left to switch the coil off
            worker = start_station_worker(station)
        wait_for(lambda: not source.output_on and source.setpoint_a == 0.0, timeout=10,
                 interval=0.01, what="the station guard to de-energise the coil")
        print(f"coil de-energised {time.monotonic() - killed_at:.2f} s after the kill ({killed})")

        run = wait_finished(client, auth_headers, run_id, timeout=60)
        assert run["state"] == "solved", run["error"]
        assert run["resumes"] == 1
        assert run["result"]["details"]["n"] == REPETITIONS
        events = get_json(client, auth_headers, f"/runs/{run_id}/events")
        assert [e["kind"] for e in events][:2] == ["worker_lost", "resumed"]
        assert "de-energised" in events[0]["message"]
        steps = assert_every_planned_step_once(client, auth_headers, run)
        abandoned = [s for s in steps if s["status"] == "abandoned"]
        assert abandoned and all("worker stopped" in s["note"] for s in abandoned)
        assert run["result"]["details"]["abandoned_steps"] == [
            [s["index"], s["note"]] for s in abandoned
        ]
    except AssertionError:
        print("".join(worker.output[-60:]))  # the dedicated station worker's log
        raise
    finally:
        worker.stop()


def test_pause_de_energises_and_resume_records_the_repetition_again(
    client, auth_headers, demo_system, celery_worker, virtual_lab
):
    run = start_run(client, auth_headers, demo_system, repetitions=REPETITIONS, dwell_s=20)
    source = virtual_lab.current_sources["X"]
    wait_for(lambda: len(all_samples(client, auth_headers, run["id"])) > 30, timeout=30,
             what="the run to record samples")
    paused = client.post(f"/api/v1/runs/{run['id']}/pause", headers=auth_headers)
    assert paused.status_code == 200 and paused.json()["pause_requested_at"]
    wait_for(lambda: get_json(client, auth_headers, f"/runs/{run['id']}")["state"] == "paused",
             timeout=10, what="the run to pause")
    assert source.setpoint_a == 0.0 and source.output_on is False
    recorded = len(all_samples(client, auth_headers, run["id"]))
    time.sleep(1.0)  # paused: the heart beats, nothing is recorded
    assert len(all_samples(client, auth_headers, run["id"])) == recorded
    again = client.post(f"/api/v1/runs/{run['id']}/pause", headers=auth_headers)
    assert again.status_code == 409 and "only a running run can be paused" in again.text

    assert client.post(f"/api/v1/runs/{run['id']}/resume", headers=auth_headers).status_code == 200
    finished = wait_finished(client, auth_headers, run["id"])
    assert finished["state"] == "solved", finished["error"]
    assert finished["result"]["details"]["n"] == REPETITIONS
    kinds = [e["kind"] for e in get_json(client, auth_headers, f"/runs/{run['id']}/events")]
    assert kinds == ["paused", "resumed"]
    steps = assert_every_planned_step_once(client, auth_headers, finished)
    assert any(s["status"] == "abandoned" and "pause" in s["note"] for s in steps)
    nothing = client.post(f"/api/v1/runs/{run['id']}/resume", headers=auth_headers)
    assert nothing.status_code == 409 and "not paused" in nothing.text


def test_ambient_disturbance_holds_and_repeats_the_step(
    client, auth_headers, demo_system, celery_worker, virtual_lab
):
    run = start_run(client, auth_headers, demo_system, repetitions=REPETITIONS, dwell_s=20,
                    interlocks={"hold_s": 10})

    def disturbance_seen():
        # A fluctuating disturbance (a passing vehicle): it must fall inside some step.
        virtual_lab.inject_fault("ambient", "disturbance")
        time.sleep(0.05)
        virtual_lab.clear_fault("ambient")
        time.sleep(0.05)
        events = get_json(client, auth_headers, f"/runs/{run['id']}/events")
        return [e for e in events if e["kind"] == "ambient_disturbance"]

    try:
        wait_for(lambda: len(all_samples(client, auth_headers, run["id"])) > 30, timeout=30,
                 what="the run to record samples")
        events = wait_for(disturbance_seen, timeout=20, interval=0, what="the interlock")
    finally:
        virtual_lab.clear_fault("ambient")
    assert "repeating the step" in events[0]["message"]
    finished = wait_finished(client, auth_headers, run["id"])
    assert finished["state"] == "solved", finished["error"]
    steps = assert_every_planned_step_once(client, auth_headers, finished)
    interrupted = [s for s in steps if s["status"] == "abandoned"]
    assert interrupted and all("interlock: ambient disturbance" in s["note"]
                               for s in interrupted)


def test_persistent_low_quality_fails_the_run_with_coils_safe(
    client, auth_headers, demo_system, celery_worker, virtual_lab
):
    run = start_run(client, auth_headers, demo_system, repetitions=REPETITIONS, dwell_s=20,
                    interlocks={"hold_s": 5, "max_repeats": 2})
    wait_for(lambda: len(all_samples(client, auth_headers, run["id"])) > 10, timeout=30,
             what="the run to record samples")
    virtual_lab.inject_fault("magnetometer", "low_quality")
    try:
        failed = wait_finished(client, auth_headers, run["id"])
    finally:
        virtual_lab.clear_fault("magnetometer")
    assert failed["state"] == "failed"
    assert "interrupted 3 times" in failed["error"] and "quality 20 below 50" in failed["error"]
    kinds = [e["kind"] for e in get_json(client, auth_headers, f"/runs/{run['id']}/events")]
    assert kinds == ["magnetometer_quality"] * 2
    source = virtual_lab.current_sources["X"]
    assert source.setpoint_a == 0.0 and source.output_on is False
    assert len(all_samples(client, auth_headers, run["id"])) > 10  # the data is kept


def test_over_current_stops_the_run_at_once_with_coils_safe(
    client, auth_headers, demo_system, celery_worker, virtual_lab
):
    run = start_run(client, auth_headers, demo_system, repetitions=REPETITIONS, dwell_s=20)
    wait_for(lambda: len(all_samples(client, auth_headers, run["id"])) > 10, timeout=30,
             what="the run to record samples")
    virtual_lab.inject_fault("current_source X", "runaway")
    try:
        failed = wait_finished(client, auth_headers, run["id"])
    finally:
        virtual_lab.clear_fault("current_source X")
    assert failed["state"] == "failed"
    assert "over-current interlock: axis X measured" in failed["error"]
    assert "0.950000 A commanded" in failed["error"]
    source = virtual_lab.current_sources["X"]
    assert source.setpoint_a == 0.0 and source.output_on is False
    assert get_json(client, auth_headers, f"/runs/{run['id']}/events") == []  # no repeat


def test_a_stray_malformed_line_is_skipped_and_a_broken_link_fails_the_run(
    client, auth_headers, demo_system, celery_worker, virtual_lab
):
    run = start_run(client, auth_headers, demo_system, repetitions=REPETITIONS, dwell_s=20)

    def one_bad_line_seen():
        # Shorter than one GSM-19 cycle (15 ms at 200x): at most one garbage line each time.
        virtual_lab.inject_fault("magnetometer", "garbage")
        time.sleep(0.01)
        virtual_lab.clear_fault("magnetometer")
        time.sleep(0.1)
        events = get_json(client, auth_headers, f"/runs/{run['id']}/events")
        return [e for e in events if e["kind"] == "instrument_retry"]

    try:
        wait_for(lambda: len(all_samples(client, auth_headers, run["id"])) > 10, timeout=30,
                 what="the run to record samples")
        skipped = wait_for(one_bad_line_seen, timeout=20, interval=0, what="a skipped line")
    finally:
        virtual_lab.clear_fault("magnetometer")
    assert "magnetometer: skipped a malformed answer" in skipped[0]["message"]
    assert wait_finished(client, auth_headers, run["id"])["state"] == "solved"

    broken = start_run(client, auth_headers, demo_system, repetitions=REPETITIONS, dwell_s=20)
    wait_for(lambda: len(all_samples(client, auth_headers, broken["id"])) > 10, timeout=30,
             what="the run to record samples")
    virtual_lab.inject_fault("magnetometer", "garbage")
    try:
        failed = wait_finished(client, auth_headers, broken["id"])
    finally:
        virtual_lab.clear_fault("magnetometer")
    assert failed["state"] == "failed"
    assert "magnetometer: 3 malformed answers in a row" in failed["error"]
    source = virtual_lab.current_sources["X"]
    assert source.setpoint_a == 0.0 and source.output_on is False
