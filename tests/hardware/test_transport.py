"""SerialTransport and RecordingTransport over a real pty."""

from __future__ import annotations

import os
import socket
import time
import tty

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


def test_a_port_whose_other_end_hung_up_fails_with_instrument_errors():
    master, slave = os.openpty()
    tty.setraw(slave)
    transport = SerialTransport(os.ttyname(slave))
    try:
        os.close(master)  # an unplugged USB adapter: every port operation fails
        for attempt in (transport.clear_input, lambda: transport.read_line(0.5)):
            with pytest.raises(InstrumentError, match="failed") as info:
                attempt()
            assert not isinstance(info.value, InstrumentTimeout)
        with pytest.raises(InstrumentError, match="write to /dev/pts/.* failed"):
            transport.write(b"*IDN?\n")
    finally:
        transport.close()
        os.close(slave)


# -- pyserial URLs: a serial port behind a TCP serial server --------------------------------


@pytest.fixture
def tcp_server():
    """A listening TCP socket on 127.0.0.1 standing in for a serial device server."""
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(2.0)
    yield server
    server.close()


def recv_exactly(conn: socket.socket, size: int) -> bytes:
    conn.settimeout(1.0)
    data = b""
    while len(data) < size:
        chunk = conn.recv(size - len(data))
        if not chunk:
            break
        data += chunk
    return data


def test_socket_url_exchanges_exact_bytes(tcp_server):
    url = f"socket://127.0.0.1:{tcp_server.getsockname()[1]}"
    transport = SerialTransport(url)
    conn, _ = tcp_server.accept()
    try:
        transport.write(b"*IDN?\n")
        assert recv_exactly(conn, 6) == b"*IDN?\n"
        conn.sendall(b"GAUSSLAB,VCS-2A\r\n194512.3 485")
        assert transport.read_line(1.0, b"\r\n") == b"GAUSSLAB,VCS-2A\r\n"
        with pytest.raises(InstrumentTimeout, match=r"socket://.*b'194512\.3 485'"):
            transport.read_line(0.1, b"\r\n")
        conn.sendall(b"32.17 99\r\n")
        assert transport.read_line(1.0, b"\r\n") == b"194512.3 48532.17 99\r\n"
        conn.sendall(b"OLD\n")
        time.sleep(0.05)
        transport.clear_input()
        conn.sendall(b"NEW\n")
        assert transport.read_line(1.0) == b"NEW\n"
    finally:
        transport.close()
        conn.close()


def test_socket_url_is_not_locked_and_a_closed_peer_is_an_instrument_error(tcp_server):
    url = f"socket://127.0.0.1:{tcp_server.getsockname()[1]}"
    first = SerialTransport(url)
    second = SerialTransport(url)  # exclusive applies to local devices only
    conns = [tcp_server.accept()[0] for _ in range(2)]
    try:
        conns[0].close()  # the device server drops the connection
        with pytest.raises(InstrumentError, match=f"read from {url} failed"):
            first.read_line(1.0)
        conns[1].sendall(b"OK\n")
        assert second.read_line(1.0) == b"OK\n"
    finally:
        first.close()
        second.close()
        conns[1].close()


def test_unreachable_or_unknown_url_is_an_instrument_error(tcp_server):
    port = tcp_server.getsockname()[1]
    tcp_server.close()  # nothing listens there any more
    with pytest.raises(InstrumentError, match=f"cannot open serial port socket://127.0.0.1:{port}"):
        SerialTransport(f"socket://127.0.0.1:{port}")
    with pytest.raises(InstrumentError, match="cannot open serial port nosuch://x"):
        SerialTransport("nosuch://x")
