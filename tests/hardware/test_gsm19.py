"""GSM-19 line parser and driver on exact bytes."""

from __future__ import annotations

import re
import time
from datetime import UTC, datetime, timedelta

import pytest

from gausslab.hardware.clock import AcceleratedClock
from gausslab.hardware.errors import InstrumentError, InstrumentTimeout, MalformedResponse
from gausslab.hardware.gsm19 import GSM19, Reading, parse_line
from gausslab.hardware.transport import RecordingTransport, SerialTransport
from gausslab.sim.emulators import GSM19Emulator
from gausslab.sim.world import World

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


# -- triggered mode ---------------------------------------------------------------------


def test_triggered_mode_writes_the_trigger_and_reads_one_reading(peer, fixed_clock):
    transport = RecordingTransport(SerialTransport(peer.port))
    magnetometer = GSM19(transport, fixed_clock, mode="triggered")
    try:
        peer.script(
            (b"T\r\n", b"194512.3 48532.17 99\r\n"), (b"T\r\n", b"194512.9 48532.25 98\r\n")
        )
        first = magnetometer.read_reading(timeout=1.0)
        second = magnetometer.trigger(timeout=1.0)
        assert first == Reading(
            time=datetime(2026, 3, 1, 19, 45, 12, 300000, tzinfo=UTC), field_nt=48532.17, quality=99
        )
        assert (second.time.microsecond, second.field_nt, second.quality) == (900000, 48532.25, 98)
        assert transport.written == b"T\r\nT\r\n"
        assert peer.received == b"T\r\nT\r\n"
        assert peer.unexpected == []
    finally:
        magnetometer.close()


def test_triggered_mode_drops_a_late_answer_to_an_earlier_trigger(peer, fixed_clock):
    magnetometer = GSM19(SerialTransport(peer.port), fixed_clock, mode="triggered")
    try:
        peer.script((b"T\r\n", None))  # the instrument misses the first trigger ...
        with pytest.raises(InstrumentTimeout, match=r"no reading within 0\.2 s"):
            magnetometer.trigger(timeout=0.2)
        peer.send(b"194511.0 48500.00 99\r\n")  # ... and answers late
        time.sleep(0.05)
        peer.script((b"T\r\n", b"194512.3 48532.17 99\r\n"))
        assert magnetometer.field_nt == 48532.17
        assert peer.received == b"T\r\nT\r\n"
    finally:
        magnetometer.close()


def test_triggered_answer_older_than_a_cycle_is_a_frozen_output(peer, fixed_clock):
    magnetometer = GSM19(SerialTransport(peer.port), fixed_clock, mode="triggered")
    try:
        peer.script((b"T\r\n", b"194508.0 48532.17 99\r\n"))  # 5 s before the 19:45:13 trigger
        with pytest.raises(InstrumentError, match=r"5\.0 s older than the trigger"):
            magnetometer.trigger(timeout=1.0)
    finally:
        magnetometer.close()


def test_triggered_malformed_answer_raises_with_the_bytes(peer, fixed_clock):
    magnetometer = GSM19(SerialTransport(peer.port), fixed_clock, mode="triggered")
    try:
        peer.script((b"T\r\n", b"ERR\r\n"))
        with pytest.raises(MalformedResponse, match=r"b'ERR\\r\\n'"):
            magnetometer.trigger(timeout=1.0)
    finally:
        magnetometer.close()


def test_continuous_reading_that_repeats_a_time_stamp_is_a_frozen_output(peer, fixed_clock):
    magnetometer = GSM19(SerialTransport(peer.port), fixed_clock)
    try:
        peer.send(b"194512.3 48532.17 99\r\n" * 2)
        magnetometer.read_reading(timeout=1.0)
        with pytest.raises(InstrumentError, match=r"frozen: b'194512\.3 48532\.17 99\\r\\n'"):
            magnetometer.read_reading(timeout=1.0)
    finally:
        magnetometer.close()


def test_unknown_mode_is_refused(peer, fixed_clock):
    transport = SerialTransport(peer.port)
    try:
        with pytest.raises(ValueError, match="mode must be one of"):
            GSM19(transport, fixed_clock, mode="burst")
    finally:
        transport.close()


# -- through the emulator: triggered mode and the frozen/disconnect faults ------------------


@pytest.fixture
def sim():
    """A quiet world, a 200x clock and a started emulator factory."""
    world = World(seed=9, drift_nt_per_sqrt_s=0.0, diurnal_amplitude_nt=0.0)
    clock = AcceleratedClock(time.time(), datetime(2026, 3, 1, 1, 0, tzinfo=UTC), 200.0)
    made: list[GSM19Emulator] = []

    def start(**kwargs) -> GSM19Emulator:
        made.append(GSM19Emulator(world, clock, **kwargs))
        made[-1].start()
        return made[-1]

    yield world, clock, start
    for emulator in made:
        emulator.stop()


def test_triggered_emulator_is_silent_until_triggered_and_measures_at_the_trigger(sim):
    world, clock, start = sim
    emulator = start(mode="triggered")
    transport = RecordingTransport(SerialTransport(emulator.port))
    try:
        with pytest.raises(InstrumentTimeout, match=r"received b''"):
            transport.read_line(0.2, b"\r\n")  # 40 s of simulated time: no streaming
        world.set_current("X", 0.5)
        magnetometer = GSM19(transport, clock, mode="triggered")
        before = clock.now()
        reading = magnetometer.read_reading()
        after = clock.now()
        assert before - timedelta(seconds=0.1) < reading.time <= after
        assert reading.field_nt == pytest.approx(world.total_field_nt(reading.time), abs=0.45)
        assert reading.quality == 99
        line = transport.log[-1][1]
        assert re.fullmatch(rb"\d{6}\.\d \d{5}\.\d{2} 99\r\n", line)
        assert magnetometer.trigger().time >= reading.time
        assert transport.written == b"T\r\n" * 2
        assert emulator.triggers == 2
        assert GSM19Emulator(world, clock).mode == "continuous"
        with pytest.raises(ValueError, match="mode must be one of"):
            GSM19Emulator(world, clock, mode="burst")
    finally:
        transport.close()


def test_frozen_emulator_is_noticed_in_both_modes(sim):
    _, clock, start = sim
    streaming = start(cycle_s=0.3)
    triggered = start(mode="triggered")
    continuous = GSM19(SerialTransport(streaming.port), clock, cycle_s=0.3)
    asked = GSM19(SerialTransport(triggered.port), clock, mode="triggered")
    try:
        continuous.read_reading()
        asked.trigger()
        streaming.fault = triggered.fault = "frozen"
        with pytest.raises(InstrumentError, match="GSM-19 output frozen"):
            for _ in range(3):
                continuous.read_reading()
        time.sleep(0.03)  # 6 s of simulated time: more than a cycle
        with pytest.raises(InstrumentError, match="older than the trigger"):
            asked.trigger()
        streaming.fault = triggered.fault = None
        asked.trigger()
    finally:
        continuous.close()
        asked.close()


def test_disconnected_emulator_fails_the_driver_and_reappears_on_a_new_port(sim):
    _, clock, start = sim
    emulator = start(cycle_s=0.3)
    old_port = emulator.port
    magnetometer = GSM19(SerialTransport(old_port), clock, cycle_s=0.3)
    try:
        magnetometer.read_reading()
        emulator.fault = "disconnect"
        with pytest.raises(InstrumentError, match=f"read from {old_port} failed") as info:
            for _ in range(50):
                magnetometer.read_reading(timeout=0.5)
        assert not isinstance(info.value, InstrumentTimeout)
        emulator.fault = None
        assert emulator.port != old_port
        again = GSM19(SerialTransport(emulator.port), clock, cycle_s=0.3)
        try:
            assert again.read_reading().quality == 99
        finally:
            again.close()
    finally:
        magnetometer.close()
