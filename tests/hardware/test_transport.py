"""SerialTransport and RecordingTransport over a real pty."""

from __future__ import annotations

import time

import pytest

from gausslab.hardware.errors import InstrumentError, InstrumentTimeout
from gausslab.hardware.transport import RecordingTransport, SerialTransport


def test_write_sends_exact_bytes_and_read_line_returns_one_line(peer):
    transport = SerialTransport(peer.port)
    try:
        transport.write(b"*IDN?\n")
        peer.send(b"ONE\nTWO\n")
        assert transport.read_line(1.0) == b"ONE\n"
        assert transport.read_line(1.0) == b"TWO\n"
        deadline = time.monotonic() + 1
        while peer.received != b"*IDN?\n" and time.monotonic() < deadline:
            time.sleep(0.01)
        assert peer.received == b"*IDN?\n"
    finally:
        transport.close()


def test_timeout_reports_partial_bytes_and_keeps_them_for_the_next_line(peer):
    transport = SerialTransport(peer.port)
    try:
        peer.send(b"194512.3 485")
        started = time.monotonic()
        with pytest.raises(InstrumentTimeout, match=r"b'194512\.3 485'") as info:
            transport.read_line(0.2, b"\r\n")
        assert 0.2 <= time.monotonic() - started < 1.0
        assert info.value.received == b"194512.3 485"
        peer.send(b"32.17 99\r\n")
        assert transport.read_line(1.0, b"\r\n") == b"194512.3 48532.17 99\r\n"
    finally:
        transport.close()


def test_clear_input_discards_unread_bytes(peer):
    transport = SerialTransport(peer.port)
    try:
        peer.send(b"OLD\npart")
        time.sleep(0.1)
        transport.clear_input()
        peer.send(b"NEW\n")
        assert transport.read_line(1.0) == b"NEW\n"
    finally:
        transport.close()


def test_recording_transport_logs_every_byte(peer):
    transport = RecordingTransport(SerialTransport(peer.port))
    try:
        transport.write(b"MEAS:CURR?\n")
        peer.send(b"+9.50012E-01\n")
        assert transport.read_line(1.0) == b"+9.50012E-01\n"
        assert transport.log == [("write", b"MEAS:CURR?\n"), ("read", b"+9.50012E-01\n")]
        assert transport.written == b"MEAS:CURR?\n"
    finally:
        transport.close()


def test_port_is_locked_against_a_second_opener(peer):
    first = SerialTransport(peer.port)
    try:
        with pytest.raises(InstrumentError, match="cannot open serial port"):
            SerialTransport(peer.port)
    finally:
        first.close()
    SerialTransport(peer.port).close()  # free again once closed


def test_missing_port_is_an_instrument_error():
    with pytest.raises(InstrumentError, match="/dev/nonexistent-gausslab"):
        SerialTransport("/dev/nonexistent-gausslab")
