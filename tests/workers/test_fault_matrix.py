"""Fault injection per device, each with its expected outcome, on a virtual lab with every
kind of instrument: Modbus TCP current sources (with their watchdog), 34401A voltmeters over
shunts and the fluxgate under test. The acquisition runs in this process (the worker tests
cover the Celery path); the instruments are real emulators on ptys and sockets.

Outcomes: the run fails with the device named, the data recorded so far is kept, and the
coils end de-energised — by the station's safe state; when the source cannot be reached, by
its communication watchdog; when it answers but refuses (busy), by the station guard, which
repeats the safe state until the source accepts it."""

import secrets
import threading

import pytest

from gausslab.db import session_factory
from gausslab.runs import acquisition, solving
from gausslab.runs.models import Run, RunState, Sample
from gausslab.runs.station_lock import unsafe_marker
from gausslab.sim.lab import VirtualLab
from tests.helpers import wait_for

WATCHDOG_S = 2.0  # the descriptor's Modbus watchdog


@pytest.fixture(scope="module")
def full_lab():
    with VirtualLab(seed=7, acceleration=200, current_sources="modbus", ammeters="34401a",
                    fluxgate=True, name=f"faults-{secrets.token_hex(3)}") as lab:
        yield lab


def create(db_session, demo_system, lab, body):
    from pydantic import TypeAdapter

    from gausslab.auth.models import User
    from gausslab.runs.schemas import RunCreate
    from gausslab.runs.service import create_run

    operator = db_session.query(User).filter_by(role="technician").first()
    data = TypeAdapter(RunCreate).validate_python({"coil_system_id": demo_system["id"], **body})
    run = create_run(db_session, data, operator=operator, station=lab.name)
    db_session.commit()
    return run.id


def samples(run_id, channel=None):
    with session_factory()() as session:
        query = session.query(Sample).filter(Sample.run_id == run_id)
        if channel:
            query = query.filter(Sample.channel == channel)
        return query.count()


def run_state(run_id):
    with session_factory()() as session:
        run = session.get(Run, run_id)
        return run.state, run.error


def acquire_in_background(run_id, lab):
    thread = threading.Thread(
        target=acquisition.acquire, args=(session_factory(), run_id, lab.open_station),
        daemon=True)
    thread.start()
    return thread


def guard_check(lab):
    """What the station worker's guard does every second."""
    assert acquisition.guard_station(session_factory(), lab.name, lab.open_station) == []


def all_off(lab):
    return all(not s.output_on and s.setpoint_a == 0.0 for s in lab.current_sources.values())


COIL_CONSTANT = {"axis": "X", "current_a": 0.95, "repetitions": 6, "dwell_s": 20}
MAGNETOMETER = {"procedure": "magnetometer", "repetitions": 2, "dwell_s": 20}


@pytest.mark.parametrize(
    ("device", "fault", "body", "error", "safe_by"),
    [
        ("current_source X", "no_response", COIL_CONSTANT, "current source X", "watchdog"),
        ("current_source X", "exception", COIL_CONSTANT, "DEVICE BUSY", "guard"),
        ("current_source X", "disconnect", COIL_CONSTANT, "current source X", "watchdog"),
        ("ammeter X", "no_response", COIL_CONSTANT, "34401A", "station"),
        ("ammeter X", "garbage", COIL_CONSTANT, "3 malformed answers in a row", "station"),
        ("ammeter X", "disconnect", COIL_CONSTANT, "34401A", "station"),
        ("fluxgate", "silent", MAGNETOMETER, "fluxgate", "station"),
        ("fluxgate", "frozen", MAGNETOMETER, "fluxgate", "station"),
        ("fluxgate", "garbage", MAGNETOMETER, "malformed", "station"),
        ("fluxgate", "disconnect", MAGNETOMETER, "fluxgate", "station"),
    ],
)
def test_device_fault_fails_the_run_keeps_the_data_and_de_energises(
    device, fault, body, error, safe_by, db_session, demo_system, full_lab
):
    run_id = create(db_session, demo_system, full_lab, body)
    thread = acquire_in_background(run_id, full_lab)
    wait_for(lambda: samples(run_id, "field_nt") >= 5, timeout=30, what="some readings")
    full_lab.inject_fault(device, fault)
    try:
        thread.join(timeout=60)
        assert not thread.is_alive(), "the acquisition did not end"
        state, message = run_state(run_id)
        assert state == RunState.failed, message
        assert error in message
        assert samples(run_id, "field_nt") >= 5  # what was recorded is kept
        unconfirmed = "could NOT be confirmed de-energised" in message
        assert unconfirmed == (safe_by != "station")  # the run says what it could not do
        if safe_by == "guard":
            assert not all_off(full_lab)  # a busy source refused the safe state
            full_lab.clear_fault(device)
            guard_check(full_lab)
        # The station's safe state reaches every source it can still command; a source
        # it cannot reach drops its output by its own watchdog.
        timeout = WATCHDOG_S + 2.0 if safe_by == "watchdog" else 1.0
        wait_for(lambda: all_off(full_lab), timeout=timeout, interval=0.05,
                 what=f"every coil de-energised ({safe_by})")
        full_lab.clear_fault(device)
        guard_check(full_lab)  # once the source answers again, the safe state is confirmed
        assert not unsafe_marker(full_lab.name).exists()
    finally:
        full_lab.clear_fault(device)


def test_magnetometer_procedure_records_the_fluxgate_with_the_currents_of_all_axes(
    db_session, demo_system, full_lab
):
    run_id = create(db_session, demo_system, full_lab, {**MAGNETOMETER, "repetitions": 1})
    assert acquisition.acquire(session_factory(), run_id, full_lab.open_station) == \
        RunState.acquired
    n = samples(run_id, "field_nt")
    assert n > 9 * 3  # 9 steps of about 6 readings
    for channel in ("current_X_a", "current_Y_a", "current_Z_a", "dut_u_nt", "dut_v_nt",
                    "dut_w_nt"):
        assert samples(run_id, channel) == n, channel
    assert samples(run_id, "current_a") == 0
    with session_factory()() as session:  # ±25 µT per axis stays inside the ±100 µT range
        overloads = session.query(Sample).filter_by(run_id=run_id, channel="dut_overload")
        assert {s.value for s in overloads} == {0.0}
    assert all_off(full_lab)
    assert solving.solve(session_factory(), run_id) == RunState.solved, run_state(run_id)[1]
    with session_factory()() as session:
        details = session.get(Run, run_id).result.details
    # With the coil system's approximate constants (~4e-5 off) and 90° angles (0.01° off)
    # the device's sensitivities come back to a few 1e-4.
    assert details["sensitivities"] == pytest.approx(full_lab.fluxgate.sensitivity, abs=5e-4)


def test_a_run_whose_station_stays_locked_fails_saying_why(db_session, demo_system, full_lab,
                                                           monkeypatch):
    from gausslab.runs.station_lock import StationLock

    monkeypatch.setattr(acquisition, "LOCK_WAIT_S", 0.3)
    run_id = create(db_session, demo_system, full_lab, COIL_CONSTANT)
    with StationLock(full_lab.name) as other:  # held by someone else all along
        assert other.held
        assert acquisition.acquire(session_factory(), run_id, full_lab.open_station) == \
            RunState.failed
    _, message = run_state(run_id)
    assert "stayed busy for 0.3 s" in message and "nothing was energised" in message
    assert samples(run_id) == 0 and all_off(full_lab)
