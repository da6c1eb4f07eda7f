"""Fluxgate line parser and driver on exact bytes over a real pty."""

from __future__ import annotations

import time
from datetime import UTC, datetime, timedelta

import pytest

from gausslab.hardware.errors import InstrumentError, InstrumentTimeout, MalformedResponse
from gausslab.hardware.fluxgate import Fluxgate, FluxgateReading, parse_line
from gausslab.hardware.transport import RecordingTransport, SerialTransport

LINE = b"+018812.34 -000015.20 +045390.55\r\n"


def test_parse_documented_example():
    assert parse_line(LINE) == ((18812.34, -15.20, 45390.55), (False, False, False))


@pytest.mark.parametrize(
    ("line", "field", "overload"),
    [
        (
            b"+100000.00* -000015.20 +045390.55\r\n",
            (100000.0, -15.2, 45390.55),
            (True, False, False),
        ),
        (b"-000000.00 +000000.01 -100000.00*\r\n", (0.0, 0.01, -100000.0), (False, False, True)),
        (b"+000001.00* +000002.00* +000003.00*\r\n", (1.0, 2.0, 3.0), (True, True, True)),
    ],
)
def test_parse_values_and_overload_flags(line, field, overload):
    assert parse_line(line) == (field, overload)


@pytest.mark.parametrize(
    "line",
    [
        b"+018812.34 -000015.20 +045390.55\n",  # LF only
        b"+018812.34 -000015.20 +045390.55",  # no terminator
        b"018812.34 -000015.20 +045390.55\r\n",  # no sign
        b"+18812.34 -000015.20 +045390.55\r\n",  # five integer digits
        b"+018812.3 -000015.20 +045390.55\r\n",  # one decimal
        b"+018812.34  -000015.20 +045390.55\r\n",  # two spaces
        b"+018812.34 -000015.20\r\n",  # two axes
        b"+018812.34 -000015.20 +045390.55 +000001.00\r\n",  # four axes
        b"*+018812.34 -000015.20 +045390.55\r\n",  # flag before the value
        b"+01#812.34 -0000\x0015.20 +04539?.55\r\n",  # line noise
        b"\r\n",
    ],
)
def test_malformed_line_names_the_bytes(line):
    with pytest.raises(MalformedResponse) as info:
        parse_line(line)
    assert repr(line) in str(info.value)
    assert info.value.line == line


def test_driver_stamps_streamed_samples_with_the_station_clock_and_writes_nothing(
    peer, fixed_clock
):
    transport = RecordingTransport(SerialTransport(peer.port))
    fluxgate = Fluxgate(transport, fixed_clock)
    try:
        peer.send(LINE + b"+018812.40 -000015.22 +045390.51\r\n")
        first = fluxgate.read_reading(timeout=1.0)
        fixed_clock.instant += timedelta(seconds=0.1)
        stamp, field = fluxgate.read_reading(timeout=1.0)  # unpacks as (time, (bu, bv, bw))
        assert first == FluxgateReading(
            time=datetime(2026, 3, 1, 19, 45, 13, tzinfo=UTC), field_nt=(18812.34, -15.20, 45390.55)
        )
        assert not first.overloaded
        assert stamp == datetime(2026, 3, 1, 19, 45, 13, 100000, tzinfo=UTC)
        assert field == (18812.40, -15.22, 45390.51)
        assert transport.written == b""
        assert peer.received == b""
    finally:
        fluxgate.close()


def test_overloaded_sample_is_flagged_per_axis(peer, fixed_clock):
    fluxgate = Fluxgate(SerialTransport(peer.port), fixed_clock)
    try:
        peer.send(b"+018812.34 -100000.00* +045390.55\r\n")
        reading = fluxgate.read_reading(timeout=1.0)
        assert reading.overload == (False, True, False)
        assert reading.overloaded
        assert reading.field_nt[1] == -100000.0
    finally:
        fluxgate.close()


def test_readings_yields_the_requested_number_of_samples(peer, fixed_clock):
    fluxgate = Fluxgate(SerialTransport(peer.port), fixed_clock)
    try:
        peer.send(b"".join(f"+0000{k:02d}.00 +000000.00 +000000.00\r\n".encode() for k in range(5)))
        fields = [field for _, field in fluxgate.readings(3, timeout=1.0)]
        assert fields == [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (2.0, 0.0, 0.0)]
        assert fluxgate.field_nt == (3.0, 0.0, 0.0)
    finally:
        fluxgate.close()


def test_silent_fluxgate_times_out_saying_what_arrived(peer, fixed_clock):
    fluxgate = Fluxgate(SerialTransport(peer.port), fixed_clock)
    try:
        with pytest.raises(InstrumentTimeout, match=r"no sample within 0\.2 s \(received b''\)"):
            fluxgate.read_reading(timeout=0.2)
        peer.send(b"+018812.34 -0000")
        with pytest.raises(InstrumentTimeout, match=r"received b'\+018812\.34 -0000'"):
            fluxgate.read_reading(timeout=0.2)
    finally:
        fluxgate.close()


def test_malformed_line_after_a_good_one_raises_with_the_bytes(peer, fixed_clock):
    fluxgate = Fluxgate(SerialTransport(peer.port), fixed_clock)
    try:
        peer.send(LINE + b"+018812.34 ERR +045390.55\r\n")
        fluxgate.read_reading(timeout=1.0)
        with pytest.raises(MalformedResponse, match=r"b'\+018812\.34 ERR \+045390\.55\\r\\n'"):
            fluxgate.read_reading(timeout=1.0)
    finally:
        fluxgate.close()


def test_flush_discards_old_samples_and_a_tail_in_flight(peer, fixed_clock):
    fluxgate = Fluxgate(SerialTransport(peer.port), fixed_clock)
    try:
        peer.send(LINE + b"+018812.34 -00")
        time.sleep(0.1)
        fluxgate.flush()
        peer.send(b"0015.20 +045390.55\r\n+000001.00 +000002.00 +000003.00\r\n")
        assert fluxgate.read_reading(timeout=1.0).field_nt == (1.0, 2.0, 3.0)
    finally:
        fluxgate.close()


def test_frozen_output_is_an_instrument_error(peer, fixed_clock):
    fluxgate = Fluxgate(SerialTransport(peer.port), fixed_clock, frozen_after=4)
    try:
        peer.send(LINE * 4)
        for _ in range(3):
            fluxgate.read_reading(timeout=1.0)
        with pytest.raises(InstrumentError, match=r"frozen: b'\+018812\.34.*' received 4 times"):
            fluxgate.read_reading(timeout=1.0)
        # A saturated sensor legitimately repeats its limits.
        saturated = b"+100000.00* +100000.00* +100000.00*\r\n"
        peer.send(saturated * 5)
        assert all(fluxgate.read_reading(timeout=1.0).overloaded for _ in range(5))
    finally:
        fluxgate.close()
