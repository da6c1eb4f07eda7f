"""GSM-19 line parser and driver on exact bytes."""

from __future__ import annotations

import time
from datetime import UTC, datetime

import pytest

from gausslab.hardware.errors import InstrumentTimeout, MalformedResponse
from gausslab.hardware.gsm19 import GSM19, Reading, parse_line
from gausslab.hardware.transport import RecordingTransport, SerialTransport

REF = datetime(2026, 3, 1, 19, 45, 13, tzinfo=UTC)


def test_parse_documented_example():
    assert parse_line(b"194512.3 48532.17 99\r\n", REF) == Reading(
        time=datetime(2026, 3, 1, 19, 45, 12, 300000, tzinfo=UTC), field_nt=48532.17, quality=99
    )


@pytest.mark.parametrize(
    ("line", "field_nt", "quality"),
    [
        (b"194512.3 112345.67 99\r\n", 112345.67, 99),  # six integer digits above 99 999 nT
        (b"194512.3 00000.00 00\r\n", 0.0, 0),  # no signal
        (b"194512.3  48532.17  07\r\n", 48532.17, 7),  # several spaces
    ],
)
def test_parse_field_and_quality(line, field_nt, quality):
    reading = parse_line(line, REF)
    assert reading.field_nt == field_nt
    assert reading.quality == quality


@pytest.mark.parametrize(
    "line",
    [
        b"194512.3 48532.17 99\n",  # LF only
        b"194512.3 48532.17 99",  # no terminator
        b"194512 48532.17 99\r\n",  # no tenths
        b"194512.3 48532.1 99\r\n",  # one decimal
        b"194512.3 48532.17 9\r\n",  # one-digit quality
        b"194512.3 48532.17 99 01\r\n",  # extra field
        b"254512.3 48532.17 99\r\n",  # hour 25
        b"196012.3 48532.17 99\r\n",  # minute 60
        b"19#5\x0012.3 4853?.17 X9\r\n",  # line noise
        b"\r\n",
        b"",
    ],
)
def test_malformed_line_names_the_bytes(line):
    with pytest.raises(MalformedResponse) as info:
        parse_line(line, REF)
    assert repr(line) in str(info.value)
    assert info.value.line == line


def test_midnight_rollover_reading_before_midnight_read_after():
    reference = datetime(2026, 3, 2, 0, 0, 1, tzinfo=UTC)
    reading = parse_line(b"235959.9 48532.17 99\r\n", reference)
    assert reading.time == datetime(2026, 3, 1, 23, 59, 59, 900000, tzinfo=UTC)


def test_midnight_rollover_reading_after_midnight_clock_behind():
    reference = datetime(2026, 3, 1, 23, 59, 59, 500000, tzinfo=UTC)
    reading = parse_line(b"000000.4 48532.17 99\r\n", reference)
    assert reading.time == datetime(2026, 3, 2, 0, 0, 0, 400000, tzinfo=UTC)


def test_driver_reads_streamed_lines_and_writes_nothing(peer, fixed_clock):
    transport = RecordingTransport(SerialTransport(peer.port))
    magnetometer = GSM19(transport, fixed_clock)
    try:
        peer.send(b"194512.3 48532.17 99\r\n194515.3 48532.20 98\r\n")
        first = magnetometer.read_reading(timeout=1.0)
        second = magnetometer.read_reading(timeout=1.0)
        assert (first.field_nt, first.quality) == (48532.17, 99)
        assert second.time == datetime(2026, 3, 1, 19, 45, 15, 300000, tzinfo=UTC)
        assert (second.field_nt, second.quality) == (48532.20, 98)
        assert transport.written == b""
        assert peer.received == b""
    finally:
        magnetometer.close()


def test_driver_dates_readings_across_midnight(peer, fixed_clock):
    magnetometer = GSM19(SerialTransport(peer.port), fixed_clock)
    try:
        fixed_clock.instant = datetime(2026, 3, 1, 23, 59, 59, 950000, tzinfo=UTC)
        peer.send(b"235958.5 48532.17 99\r\n")
        before = magnetometer.read_reading(timeout=1.0)
        fixed_clock.instant = datetime(2026, 3, 2, 0, 0, 1, tzinfo=UTC)
        peer.send(b"000001.5 48532.18 99\r\n")
        after = magnetometer.read_reading(timeout=1.0)
        assert before.time == datetime(2026, 3, 1, 23, 59, 58, 500000, tzinfo=UTC)
        assert after.time == datetime(2026, 3, 2, 0, 0, 1, 500000, tzinfo=UTC)
    finally:
        magnetometer.close()


def test_silent_magnetometer_times_out_saying_nothing_arrived(peer, fixed_clock):
    magnetometer = GSM19(SerialTransport(peer.port), fixed_clock)
    try:
        with pytest.raises(InstrumentTimeout, match=r"no reading within 0\.2 s \(received b''\)"):
            magnetometer.read_reading(timeout=0.2)
        peer.send(b"194512.3 485")
        with pytest.raises(InstrumentTimeout, match=r"received b'194512\.3 485'"):
            magnetometer.read_reading(timeout=0.2)
    finally:
        magnetometer.close()


def test_malformed_line_after_a_good_one_raises_with_the_bytes(peer, fixed_clock):
    magnetometer = GSM19(SerialTransport(peer.port), fixed_clock)
    try:
        peer.send(b"194512.3 48532.17 99\r\n194515.3 ERR 99\r\n")
        magnetometer.read_reading(timeout=1.0)
        with pytest.raises(MalformedResponse, match=r"b'194515\.3 ERR 99\\r\\n'"):
            magnetometer.read_reading(timeout=1.0)
    finally:
        magnetometer.close()


def test_flush_discards_old_readings_and_a_tail_in_flight(peer, fixed_clock):
    magnetometer = GSM19(SerialTransport(peer.port), fixed_clock)
    try:
        peer.send(b"194509.3 48500.00 99\r\n194512.3 48")
        time.sleep(0.1)
        magnetometer.flush()
        # The rest of the line in flight arrives after the flush: dropped once.
        peer.send(b"532.17 99\r\n194515.3 48532.20 99\r\n")
        reading = magnetometer.read_reading(timeout=1.0)
        assert reading.field_nt == 48532.20
    finally:
        magnetometer.close()


def test_field_property_measures_the_total_field(peer, fixed_clock):
    magnetometer = GSM19(SerialTransport(peer.port), fixed_clock)
    try:
        peer.send(b"194512.3 48532.17 99\r\n")
        assert magnetometer.field_nt == 48532.17
    finally:
        magnetometer.close()
