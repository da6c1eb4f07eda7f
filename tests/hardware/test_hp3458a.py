"""HP 3458A driver behind a Prologix adapter: the exact bytes on a real pty."""

from __future__ import annotations

import time

import pytest

from gausslab.hardware.errors import InstrumentRejected, InstrumentTimeout, MalformedResponse
from gausslab.hardware.hp3458a import HP3458A, describe_error_register, parse_reading
from gausslab.hardware.prologix import PrologixGpib
from gausslab.hardware.shunt import InputOverload, Voltmeter
from tests.hardware.test_prologix import open_adapter

ADDR = b"++addr 22\n"
READ = b"++read eoi\n"
CONFIGURE = [
    b"PRESET NORM\n",
    b"END ALWAYS\n",
    b"OFORMAT ASCII\n",
    b"FUNC DCV,0.1\n",
    b"NPLC 10\n",
    b"AZERO ON\n",
    b"NRDGS 1,AUTO\n",
    b"TARM AUTO\n",
    b"TRIG HOLD\n",
    b"ERR?\n",
]


@pytest.fixture
def meter(peer):
    adapter = open_adapter(peer)
    meter = HP3458A(PrologixGpib(adapter, 22), name="3458A X", timeout=0.3)
    yield meter
    meter.close()


def script_configure(peer, error_register: bytes = b"0\r\n") -> None:
    peer.script((ADDR, None), *[(line, None) for line in CONFIGURE], (READ, error_register))


def test_is_a_voltmeter(meter):
    assert isinstance(meter, Voltmeter)


def test_identification(peer, meter):
    peer.script((ADDR, None), (b"ID?\n", None), (READ, b"HP3458A\r\n"))
    assert meter.id == "HP3458A"
    assert peer.received == ADDR + b"ID?\n" + READ


def test_configure_dcv_sends_the_setup_then_one_error_query(peer, meter):
    script_configure(peer)
    meter.configure_dcv(0.1, nplc=10, autozero="ON")
    assert peer.received == ADDR + b"".join(CONFIGURE) + READ
    assert peer.unexpected == []
    assert meter.range_v == 0.1
    # NPLC 10 at 50 Hz, doubled by autozero
    assert meter.reading_time_s == pytest.approx(0.4)


@pytest.mark.parametrize(
    ("range_v", "nplc", "autozero", "func", "nplc_line", "azero", "reading_time_s"),
    [
        ("AUTO", 1, "OFF", b"FUNC DCV,AUTO\n", b"NPLC 1\n", b"AZERO OFF\n", 0.02),
        (10, 100, "once", b"FUNC DCV,10\n", b"NPLC 100\n", b"AZERO ONCE\n", 2.0),
        (1.0, 0.5, "ON", b"FUNC DCV,1\n", b"NPLC 0.5\n", b"AZERO ON\n", 0.02),
    ],
)
def test_configure_variants(
    peer, meter, range_v, nplc, autozero, func, nplc_line, azero, reading_time_s
):
    lines = list(CONFIGURE)
    lines[3:6] = [func, nplc_line, azero]
    peer.script((ADDR, None), *[(line, None) for line in lines], (READ, b"0\r\n"))
    meter.configure_dcv(range_v, nplc=nplc, autozero=autozero)
    assert peer.received == ADDR + b"".join(lines) + READ
    assert meter.reading_time_s == pytest.approx(reading_time_s)


def test_error_register_is_raised_with_its_bits_and_the_commands(peer, meter):
    script_configure(peer, error_register=b"80\r\n")
    with pytest.raises(
        InstrumentRejected,
        match=r"3458A X reported error 80,'UNKNOWN COMMAND RECEIVED; PARAMETER OUT OF RANGE'"
        r" after 'PRESET NORM; .*FUNC DCV,0\.1; .*TRIG HOLD'",
    ) as info:
        meter.configure_dcv(0.1)
    assert info.value.code == 80


def test_error_register_decoding():
    assert describe_error_register(8) == "SYNTAX ERROR"
    assert describe_error_register(1 | 4) == "HARDWARE ERROR (see AUXERR?); TRIGGER TOO FAST"
    assert describe_error_register(4096) == "UNDOCUMENTED BITS 4096"


@pytest.mark.parametrize("reply", [b"what\r\n", b"-1\r\n", b"\xfe\r\n"])
def test_malformed_error_register(peer, meter, reply):
    peer.script((ADDR, None), (b"ERR?\n", None), (READ, reply))
    with pytest.raises(MalformedResponse, match="to 'ERR\\?'"):
        meter.next_error()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"range_v": 0.5},
        {"range_v": "MAX"},
        {"range_v": 0.1, "nplc": 0},
        {"range_v": 0.1, "nplc": 1001},
        {"range_v": 0.1, "nplc": float("nan")},
        {"range_v": 0.1, "autozero": "MAYBE"},
    ],
)
def test_configure_refuses_bad_arguments_before_sending_anything(peer, meter, kwargs):
    with pytest.raises(ValueError, match="3458A X"):
        meter.configure_dcv(**kwargs)
    time.sleep(0.02)
    assert peer.received == b""


@pytest.mark.parametrize(
    ("reply", "volts"),
    [
        (b"-1.234567890E-01\r\n", -0.123456789),
        (b" 9.500000123E-02\r\n", 0.09500000123),
        (b"+1.000000000E+00\r\n", 1.0),
        (b" 0.000000000E+00\r\n", 0.0),
    ],
)
def test_read_voltage_triggers_one_reading_with_trig_sgl(peer, meter, reply, volts):
    peer.script((ADDR, None), (b"TRIG SGL\n", None), (READ, reply))
    assert meter.read_voltage_v() == volts
    assert peer.received == ADDR + b"TRIG SGL\n" + READ


def test_fetch_after_a_group_execute_trigger(peer, meter):
    peer.script((ADDR, None), (b"++trg\n", None), (READ, b"-1.234567890E-01\r\n"))
    meter.transport.trigger()
    assert meter.fetch_voltage_v() == -0.123456789
    assert peer.received == ADDR + b"++trg\n" + READ


@pytest.mark.parametrize("reply", [b" 1.000000000E+38\r\n", b"-1.000000000E+38\r\n"])
def test_overload_raises(peer, meter, reply):
    peer.script((ADDR, None), (b"TRIG SGL\n", None), (READ, reply))
    with pytest.raises(InputOverload, match="3458A X: input overload") as info:
        meter.read_voltage_v()
    assert abs(info.value.reading) == 1e38


@pytest.mark.parametrize(
    "reply",
    [b"\xfe#?E+\r\n", b"9.5\r\n", b"-1.234567890E-01\n", b"1.2E-01,3.4E-01\r\n", b"HP3458A\r\n"],
)
def test_malformed_reading(peer, meter, reply):
    peer.script((ADDR, None), (b"TRIG SGL\n", None), (READ, reply))
    with pytest.raises(MalformedResponse, match="3458A X: malformed reading"):
        meter.read_voltage_v()


def test_parse_reading_keeps_all_digits():
    assert parse_reading(b"-1.234567890E-01\r\n") == -0.123456789


def test_no_reading_times_out_naming_the_trigger(peer, meter):
    with pytest.raises(
        InstrumentTimeout, match=r"3458A X: no reading after 'TRIG SGL' within 0\.3 s"
    ):
        meter.read_voltage_v()


def test_reading_timeout_includes_the_reading_time(peer, meter):
    lines = list(CONFIGURE)
    lines[4] = b"NPLC 5\n"
    peer.script((ADDR, None), *[(line, None) for line in lines], (READ, b"0\r\n"))
    meter.configure_dcv(0.1, nplc=5)  # 0.2 s per reading with autozero
    meter.timeout = 0.1
    started = time.monotonic()
    with pytest.raises(InstrumentTimeout, match=r"within 0\.3 s"):
        meter.read_voltage_v()
    assert time.monotonic() - started >= 0.3


def test_trigger_event_control(peer, meter):
    peer.script(
        (ADDR, None),
        (b"TRIG EXT\n", None),
        (b"ERR?\n", None),
        (READ, b"0\r\n"),
        (b"TRIG?\n", None),
        (READ, b"2\r\n"),
    )
    meter.trigger_event = "ext"
    assert meter.trigger_event == "EXT"
    assert peer.received == ADDR + b"TRIG EXT\nERR?\n" + READ + b"TRIG?\n" + READ


def test_trigger_event_refused_before_sending(peer, meter):
    with pytest.raises(ValueError, match="trigger event 'LEVEL' not one of"):
        meter.trigger_event = "LEVEL"
    time.sleep(0.02)
    assert peer.received == b""


@pytest.mark.parametrize("reply", [b"6\r\n", b"SGL\r\n"])
def test_unknown_trigger_code_is_malformed(peer, meter, reply):
    peer.script((ADDR, None), (b"TRIG?\n", None), (READ, reply))
    with pytest.raises(MalformedResponse, match="to 'TRIG\\?'"):
        meter.trigger_event  # noqa: B018 - the property performs the query


def test_line_frequency_must_be_positive(peer):
    adapter = open_adapter(peer)
    try:
        with pytest.raises(ValueError, match="line_frequency_hz"):
            HP3458A(PrologixGpib(adapter, 22), line_frequency_hz=0)
    finally:
        adapter.close()
