"""Prologix GPIB-USB adapter: the exact bytes on a real pty."""

from __future__ import annotations

import time

import pytest

from gausslab.hardware.errors import InstrumentError, InstrumentTimeout, MalformedResponse
from gausslab.hardware.prologix import PrologixAdapter, PrologixGpib, escape
from gausslab.hardware.transport import RecordingTransport, SerialTransport

VERSION = b"Prologix GPIB-USB Controller version 6.107\r\n"
OPEN = [
    b"++savecfg 0\n",
    b"++mode 1\n",
    b"++auto 0\n",
    b"++eoi 1\n",
    b"++eos 2\n",
    b"++eot_enable 0\n",
    b"++read_tmo_ms 1000\n",
    b"++ver\n",
]


def script_open(peer, version: bytes | None = VERSION) -> None:
    peer.script(*[(line, None) for line in OPEN[:-1]], (OPEN[-1], version))


def open_adapter(peer, **kwargs) -> PrologixAdapter:
    script_open(peer)
    transport = RecordingTransport(SerialTransport(peer.port))
    adapter = PrologixAdapter(transport, name="Prologix test", timeout=0.5, **kwargs)
    peer.received = b""
    return adapter


def wait_received(peer, expected: bytes) -> None:
    deadline = time.monotonic() + 1.0
    while len(peer.received) < len(expected) and time.monotonic() < deadline:
        time.sleep(0.005)


def port_is_free(port: str) -> bool:
    """True when the port can be opened exclusively (nobody holds it)."""
    try:
        SerialTransport(port).close()
    except InstrumentError:
        return False
    return True


@pytest.fixture
def adapter(peer):
    adapter = open_adapter(peer)
    yield adapter
    adapter.close()


def test_open_configures_the_controller_and_reads_its_version(peer):
    script_open(peer)
    adapter = PrologixAdapter(SerialTransport(peer.port), timeout=0.5)
    try:
        assert peer.received == b"".join(OPEN)
        assert peer.unexpected == []
        assert adapter.version == "Prologix GPIB-USB Controller version 6.107"
    finally:
        adapter.close()


def test_read_timeout_is_configurable(peer):
    script_open(peer)
    peer._script[6] = (b"++read_tmo_ms 250\n", None)
    adapter = PrologixAdapter(SerialTransport(peer.port), read_timeout_ms=250, timeout=0.5)
    adapter.close()
    assert b"++read_tmo_ms 250\n" in peer.received
    assert peer.unexpected == []


@pytest.mark.parametrize("read_timeout_ms", [0, 3001, 2.5, "1000"])
def test_read_timeout_out_of_the_controllers_range_is_refused(peer, read_timeout_ms):
    transport = SerialTransport(peer.port)
    try:
        with pytest.raises(ValueError, match="read_timeout_ms must be an integer 1-3000 ms"):
            PrologixAdapter(transport, read_timeout_ms=read_timeout_ms)
    finally:
        transport.close()
    assert peer.received == b""


def test_no_controller_times_out_and_releases_the_port(peer):
    script_open(peer, version=None)
    with pytest.raises(InstrumentTimeout, match=r"no answer to '\+\+ver' within 0\.3 s"):
        PrologixAdapter(SerialTransport(peer.port), timeout=0.3)
    assert port_is_free(peer.port)


def test_something_else_on_the_port_is_malformed(peer):
    script_open(peer, version=b"GAUSSLAB,VCS-2A,SIM-X,0.1.0\r\n")
    with pytest.raises(MalformedResponse, match=r"unexpected answer .*GAUSSLAB.* to '\+\+ver'"):
        PrologixAdapter(SerialTransport(peer.port), timeout=0.5)
    assert port_is_free(peer.port)


@pytest.mark.parametrize(
    ("data", "escaped"),
    [
        (b"TRIG SGL", b"TRIG SGL"),
        (b"FUNC DCV,+1", b"FUNC DCV,\x1b+1"),
        (b"A\rB\nC\x1bD+", b"A\x1b\rB\x1b\nC\x1b\x1bD\x1b+"),
        # the manual's example: 00 01 02 13 03 10 04 27 05 43 06
        (
            bytes([0, 1, 2, 13, 3, 10, 4, 27, 5, 43, 6]),
            bytes([0, 1, 2, 27, 13, 3, 27, 10, 4, 27, 27, 5, 27, 43, 6]),
        ),
    ],
)
def test_escape_prefixes_cr_lf_esc_and_plus_with_esc(data, escaped):
    assert escape(data) == escaped


def test_address_is_sent_only_when_it_changes(peer, adapter):
    x, y = PrologixGpib(adapter, 22), PrologixGpib(adapter, 23)
    x.write(b"NPLC 10\n")
    x.write(b"AZERO ON\n")
    y.write(b"NPLC 1\n")
    x.write(b"TRIG SGL\n")
    expected = b"++addr 22\nNPLC 10\nAZERO ON\n++addr 23\nNPLC 1\n++addr 22\nTRIG SGL\n"
    wait_received(peer, expected)
    assert peer.received == expected


@pytest.mark.parametrize(
    ("data", "sent"),
    [
        (b"TRIG SGL\n", b"TRIG SGL\n"),
        (b"TRIG SGL\r\n", b"TRIG SGL\n"),  # the instrument gets LF + EOI whatever the driver used
        (b"TRIG SGL", b"TRIG SGL\n"),
        (b'DISP MSG,"I=+0.95 A"\n', b'DISP MSG,"I=\x1b+0.95 A"\n'),
        (b"LINE1\r\nLINE2\n", b"LINE1\x1b\r\x1b\nLINE2\n"),  # inner CR LF is data
    ],
)
def test_write_removes_the_terminator_escapes_and_ends_with_lf(peer, adapter, data, sent):
    PrologixGpib(adapter, 9).write(data)
    expected = b"++addr 9\n" + sent
    wait_received(peer, expected)
    assert peer.received == expected


def test_read_line_addresses_the_instrument_to_talk(peer, adapter):
    meter = PrologixGpib(adapter, 22)
    peer.script((b"++addr 22\n", None), (b"ID?\n", None), (b"++read eoi\n", b"HP3458A\r\n"))
    meter.write(b"ID?\n")
    assert meter.read_line(0.5) == b"HP3458A\r\n"
    assert peer.received == b"++addr 22\nID?\n++read eoi\n"
    assert peer.unexpected == []


def test_a_silent_instrument_times_out_naming_its_address(peer, adapter):
    meter = PrologixGpib(adapter, 22)
    with pytest.raises(
        InstrumentTimeout,
        match=r"Prologix test: GPIB 22 sent no complete line within 0\.2 s \(received b''\)",
    ):
        meter.read_line(0.2)
    assert peer.received == b"++addr 22\n++read eoi\n"


def test_trigger_and_device_clear(peer, adapter):
    x, y = PrologixGpib(adapter, 22), PrologixGpib(adapter, 23)
    x.trigger()
    y.device_clear()
    adapter.trigger(22, 23)
    x.write(b"TRIG HOLD\n")  # the address is sent again after a multi-address ++trg
    expected = b"++addr 22\n++trg\n++addr 23\n++clr\n++trg 22 23\n++addr 22\nTRIG HOLD\n"
    wait_received(peer, expected)
    assert peer.received == expected


@pytest.mark.parametrize("addresses", [(), (31,), (-1,), tuple(range(16))])
def test_trigger_refuses_bad_address_lists(peer, adapter, addresses):
    with pytest.raises(ValueError):
        adapter.trigger(*addresses)
    time.sleep(0.02)
    assert peer.received == b""


@pytest.mark.parametrize("address", [31, -1, 5.0, "22"])
def test_invalid_gpib_address(adapter, address):
    with pytest.raises(ValueError, match="GPIB primary address must be an integer 0-30"):
        PrologixGpib(adapter, address)


def test_one_driver_per_address(adapter):
    PrologixGpib(adapter, 22)
    with pytest.raises(ValueError, match="address 22 is already in use"):
        PrologixGpib(adapter, 22)


def test_the_last_instrument_to_close_releases_the_port(peer):
    adapter = open_adapter(peer)
    x, y = PrologixGpib(adapter, 22), PrologixGpib(adapter, 23)
    x.close()
    x.close()  # twice is harmless
    assert not port_is_free(peer.port)
    y.write(b"NPLC 1\n")  # still works
    y.close()
    assert port_is_free(peer.port)
    with pytest.raises(InstrumentError, match="is closed"):
        PrologixGpib(adapter, 24)
