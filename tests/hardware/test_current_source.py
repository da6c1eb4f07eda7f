"""SCPI current-source driver: the exact bytes over a real pty."""

from __future__ import annotations

import time

import pytest

from gausslab.hardware.current_source import ScpiCurrentSource
from gausslab.hardware.errors import InstrumentRejected, InstrumentTimeout, MalformedResponse
from gausslab.hardware.transport import RecordingTransport, SerialTransport

OK = b'0,"No error"\n'


@pytest.fixture
def source(peer):
    transport = RecordingTransport(SerialTransport(peer.port))
    src = ScpiCurrentSource(transport, max_current_a=2.0, name="current source X", timeout=0.5)
    yield src
    src.close()


def wait_received(peer, expected: bytes) -> None:
    deadline = time.monotonic() + 1.0
    while len(peer.received) < len(expected) and time.monotonic() < deadline:
        time.sleep(0.005)


def test_identification(peer, source):
    peer.script((b"*IDN?\n", b"GAUSSLAB,VCS-2A,SIM-X,0.1.0\n"))
    assert source.id == "GAUSSLAB,VCS-2A,SIM-X,0.1.0"
    assert peer.received == b"*IDN?\n"


@pytest.mark.parametrize(
    ("current_a", "command"),
    [
        (0.95, b"SOUR:CURR 0.950000\n"),
        (-0.95, b"SOUR:CURR -0.950000\n"),
        (1, b"SOUR:CURR 1.000000\n"),
        (2.0, b"SOUR:CURR 2.000000\n"),  # the limit itself is allowed
        (0.0000004, b"SOUR:CURR 0.000000\n"),
    ],
)
def test_set_current_sends_fixed_point_then_checks_errors(peer, source, current_a, command):
    peer.script((command, None), (b"SYST:ERR?\n", OK))
    source.current_setpoint_a = current_a
    assert peer.received == command + b"SYST:ERR?\n"
    assert peer.unexpected == []


def test_read_setpoint_output_and_measured_current(peer, source):
    peer.script(
        (b"SOUR:CURR?\n", b"+9.50000E-01\n"),
        (b"OUTP?\n", b"1\n"),
        (b"MEAS:CURR?\n", b"+9.50012E-01\n"),
    )
    assert source.current_setpoint_a == 0.95
    assert source.output_enabled is True
    assert source.current_a == 0.950012
    assert peer.received == b"SOUR:CURR?\nOUTP?\nMEAS:CURR?\n"


def test_output_on_and_off(peer, source):
    peer.script(
        (b"OUTP ON\n", None), (b"SYST:ERR?\n", OK), (b"OUTP OFF\n", None), (b"SYST:ERR?\n", OK)
    )
    source.output_enabled = True
    source.output_enabled = False
    assert peer.received == b"OUTP ON\nSYST:ERR?\nOUTP OFF\nSYST:ERR?\n"


def test_instrument_error_is_raised_with_code_and_command(peer, source):
    peer.script((b"SOUR:CURR 1.900000\n", None), (b"SYST:ERR?\n", b'-222,"Data out of range"\n'))
    with pytest.raises(
        InstrumentRejected, match=r"-222.*Data out of range.*SOUR:CURR 1\.900000"
    ) as info:
        source.current_setpoint_a = 1.9
    assert (info.value.code, info.value.description) == (-222, "Data out of range")


@pytest.mark.parametrize("current_a", [2.000001, -2.5, 100.0, float("nan"), float("inf")])
def test_software_limit_refuses_before_sending_anything(peer, source, current_a):
    with pytest.raises(ValueError, match=r"software current limit of ±2 A"):
        source.current_setpoint_a = current_a
    time.sleep(0.05)
    assert source.transport.log == []
    assert peer.received == b""


def test_no_response_times_out_naming_the_command(peer, source):
    with pytest.raises(InstrumentTimeout, match=r"current source X: no response to 'MEAS:CURR\?'"):
        source.current_a  # noqa: B018 - the property performs the query


@pytest.mark.parametrize(
    ("reply", "attribute"),
    [(b"garbage\n", "current_a"), (b"\xfe#?E+\n", "current_a"), (b"2\n", "output_enabled")],
)
def test_malformed_response(peer, source, reply, attribute):
    command = {"current_a": b"MEAS:CURR?\n", "output_enabled": b"OUTP?\n"}[attribute]
    peer.script((command, reply))
    with pytest.raises(MalformedResponse):
        getattr(source, attribute)


def test_malformed_error_queue_response(peer, source):
    peer.script((b"OUTP ON\n", None), (b"SYST:ERR?\n", b"what?\n"))
    with pytest.raises(MalformedResponse, match=r"'what\?' to 'SYST:ERR\?'"):
        source.output_enabled = True


def test_safe_state_sends_zero_then_output_off(peer, source):
    peer.script(
        (b"SOUR:CURR 0.000000\n", None),
        (b"SYST:ERR?\n", OK),
        (b"OUTP OFF\n", None),
        (b"SYST:ERR?\n", OK),
    )
    assert source.safe_state() is True
    assert peer.received == b"SOUR:CURR 0.000000\nSYST:ERR?\nOUTP OFF\nSYST:ERR?\n"


def test_safe_state_on_a_dead_source_never_raises_and_still_tries_output_off(peer, source):
    source.timeout = 0.1
    assert source.safe_state() is False
    expected = b"SOUR:CURR 0.000000\nSYST:ERR?\nOUTP OFF\nSYST:ERR?\n"
    wait_received(peer, expected)
    assert peer.received == expected


def test_late_answer_to_a_timed_out_query_is_not_taken_for_the_next(peer, source):
    source.timeout = 0.1
    with pytest.raises(InstrumentTimeout):
        source.current_a  # noqa: B018
    peer.send(b"+1.00000E+00\n")  # the late answer
    time.sleep(0.05)
    peer.script((b"SOUR:CURR?\n", b"+5.00000E-01\n"))
    assert source.current_setpoint_a == 0.5


def test_max_current_must_be_positive(peer):
    transport = SerialTransport(peer.port)
    try:
        with pytest.raises(ValueError, match="max_current_a"):
            ScpiCurrentSource(transport, max_current_a=0)
    finally:
        transport.close()
