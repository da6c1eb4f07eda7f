"""Agilent 34401A driver over RS-232: the exact bytes on a real pty."""

from __future__ import annotations

import time

import pytest

from gausslab.hardware.agilent34401a import Agilent34401A
from gausslab.hardware.errors import InstrumentRejected, InstrumentTimeout, MalformedResponse
from gausslab.hardware.shunt import InputOverload, Voltmeter
from gausslab.hardware.transport import RecordingTransport, SerialTransport

OK = b'+0,"No error"\r\n'  # what a real 34401A answers, CR LF on RS-232
ERR = b"SYST:ERR?\n"


@pytest.fixture
def dmm(peer):
    transport = RecordingTransport(SerialTransport(peer.port))
    dmm = Agilent34401A(transport, name="34401A Y", timeout=0.3)
    yield dmm
    dmm.close()


def configure_script(conf: bytes, nplc: bytes) -> list[tuple[bytes, bytes | None]]:
    return [
        (b"SYST:REM\n", None),
        (b"*RST\n", None),
        (b"*CLS\n", None),
        (conf, None),
        (ERR, OK),
        (nplc, None),
        (ERR, OK),
        (b"TRIG:SOUR BUS\n", None),
        (ERR, OK),
    ]


def test_is_a_voltmeter(dmm):
    assert isinstance(dmm, Voltmeter)


def test_identification_drops_the_cr_of_cr_lf(peer, dmm):
    peer.script((b"*IDN?\n", b"HEWLETT-PACKARD,34401A,0,11-5-2\r\n"))
    assert dmm.id == "HEWLETT-PACKARD,34401A,0,11-5-2"
    assert peer.received == b"*IDN?\n"


def test_plus_zero_no_error_parses(peer, dmm):
    peer.script((ERR, OK), (ERR, b'-113,"Undefined header"\r\n'))
    assert dmm.next_error() == (0, "No error")
    assert dmm.next_error() == (-113, "Undefined header")


def test_configure_dcv_remote_first_then_each_setting_checked(peer, dmm):
    script = configure_script(b"CONF:VOLT:DC 0.1,1E-07\n", b"VOLT:DC:NPLC 10\n")
    peer.script(*script)
    dmm.configure_dcv(0.1, nplc=10)
    assert peer.received == b"".join(line for line, _ in script)
    assert peer.unexpected == []
    assert dmm.range_v == 0.1
    assert dmm.reading_time_s == pytest.approx(0.4)  # 10 PLC at 50 Hz, doubled by autozero


@pytest.mark.parametrize(
    ("range_v", "nplc", "conf", "nplc_line"),
    [
        (1, 10, b"CONF:VOLT:DC 1,1E-06\n", b"VOLT:DC:NPLC 10\n"),
        (10.0, 1, b"CONF:VOLT:DC 10,3E-05\n", b"VOLT:DC:NPLC 1\n"),
        (100, 100, b"CONF:VOLT:DC 100,3E-05\n", b"VOLT:DC:NPLC 100\n"),
        (0.1, 0.02, b"CONF:VOLT:DC 0.1,1E-05\n", b"VOLT:DC:NPLC 0.02\n"),
        (1000, 0.2, b"CONF:VOLT:DC 1000,1E-02\n", b"VOLT:DC:NPLC 0.2\n"),
        ("auto", 10, b"CONF:VOLT:DC DEF,DEF\n", b"VOLT:DC:NPLC 10\n"),
    ],
)
def test_configure_resolution_follows_nplc(peer, dmm, range_v, nplc, conf, nplc_line):
    script = configure_script(conf, nplc_line)
    peer.script(*script)
    dmm.configure_dcv(range_v, nplc=nplc)
    assert peer.received == b"".join(line for line, _ in script)


def test_rejected_setting_stops_the_configuration(peer, dmm):
    peer.script(
        (b"SYST:REM\n", None),
        (b"*RST\n", None),
        (b"*CLS\n", None),
        (b"CONF:VOLT:DC 1,1E-06\n", None),
        (ERR, b'-113,"Undefined header"\r\n'),
    )
    with pytest.raises(
        InstrumentRejected,
        match=r"34401A Y reported error -113,'Undefined header' after 'CONF:VOLT:DC 1,1E-06'",
    ) as info:
        dmm.configure_dcv(1)
    assert (info.value.code, info.value.description) == (-113, "Undefined header")
    time.sleep(0.02)
    assert b"NPLC" not in peer.received


@pytest.mark.parametrize(
    "kwargs", [{"range_v": 2}, {"range_v": "MAX"}, {"range_v": 1, "nplc": 5}, {"nplc": 0}]
)
def test_configure_refuses_bad_arguments_before_sending_anything(peer, dmm, kwargs):
    with pytest.raises(ValueError, match="34401A Y"):
        dmm.configure_dcv(**kwargs)
    time.sleep(0.02)
    assert peer.received == b""


@pytest.mark.parametrize(
    ("reply", "volts"),
    [
        (b"+9.50000123E-02\r\n", 0.0950000123),
        (b"-4.98748741E-01\r\n", -0.498748741),
        (b"+9.50000123E-02\n", 0.0950000123),  # LF only (as on GPIB) is accepted too
    ],
)
def test_read_voltage_is_init_trg_fetch(peer, dmm, reply, volts):
    peer.script((b"INIT\n", None), (b"*TRG\n", None), (b"FETC?\n", reply))
    assert dmm.read_voltage_v() == volts
    assert peer.received == b"INIT\n*TRG\nFETC?\n"


def test_overload_raises(peer, dmm):
    peer.script((b"INIT\n", None), (b"*TRG\n", None), (b"FETC?\n", b"+9.90000000E+37\r\n"))
    with pytest.raises(InputOverload, match=r"34401A Y: input overload \(reading \+9\.9"):
        dmm.read_voltage_v()


@pytest.mark.parametrize("reply", [b"garbage\r\n", b"\xfe#?E+\r\n", b"9.5E-02\r\n", b"\r\n"])
def test_malformed_reading(peer, dmm, reply):
    peer.script((b"INIT\n", None), (b"*TRG\n", None), (b"FETC?\n", reply))
    with pytest.raises(MalformedResponse, match="34401A Y: malformed reading"):
        dmm.read_voltage_v()


def test_no_reading_times_out_naming_the_query(peer, dmm):
    with pytest.raises(InstrumentTimeout, match=r"34401A Y: no response to 'FETC\?' within 0\.3 s"):
        dmm.read_voltage_v()


def test_trigger_source_control(peer, dmm):
    peer.script((b"TRIG:SOUR EXT\n", None), (ERR, OK), (b"TRIG:SOUR?\n", b"EXT\r\n"))
    dmm.trigger_source = "ext"
    assert dmm.trigger_source == "EXT"
    assert peer.received == b"TRIG:SOUR EXT\nSYST:ERR?\nTRIG:SOUR?\n"


def test_trigger_source_refused_before_sending(peer, dmm):
    with pytest.raises(ValueError, match="trigger source 'SOFTWARE' not one of"):
        dmm.trigger_source = "SOFTWARE"
    time.sleep(0.02)
    assert peer.received == b""


def test_nplc_reads_back(peer, dmm):
    peer.script((b"VOLT:DC:NPLC?\n", b"+1.00000000E+01\r\n"))
    assert dmm.nplc == 10.0
