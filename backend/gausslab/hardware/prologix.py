"""Prologix GPIB-USB controller: a GPIB bus behind a serial port.

A :class:`PrologixAdapter` owns the serial link to the controller and configures
it once; every instrument on the bus gets a :class:`PrologixGpib`, which is
itself a :class:`~gausslab.hardware.transport.Transport` for one GPIB address,
so an instrument driver does not know it is behind GPIB::

    adapter = PrologixAdapter(SerialTransport("/dev/ttyUSB0"))
    x = HP3458A(PrologixGpib(adapter, 22), name="3458A X")
    y = HP3458A(PrologixGpib(adapter, 23), name="3458A Y")   # same adapter, same port

Protocol (USB virtual COM port, baud rate irrelevant; every line to the controller ends in LF)
-------------------------------------------------------------------------------------------------
============================  =============================  =======================================
driver writes                 controller answers             meaning
============================  =============================  =======================================
``b"++savecfg 0\\n"``         (nothing)                      keep settings out of EEPROM (else every
                                                             address change wears it)
``b"++mode 1\\n"``            (nothing)                      controller mode (Controller-In-Charge)
``b"++auto 0\\n"``            (nothing)                      no read-after-write: an instrument
                                                             talks only on ``++read``
``b"++eoi 1\\n"``             (nothing)                      assert EOI with the last byte sent
``b"++eos 2\\n"``             (nothing)                      end each message to an instrument with
                                                             LF (0: CR LF, 1: CR, 3: none)
``b"++eot_enable 0\\n"``      (nothing)                      append nothing to what instruments send
``b"++read_tmo_ms 1000\\n"``  (nothing)                      wait up to 1000 ms for each byte on
                                                             ``++read`` (1-3000)
``b"++ver\\n"``               ``b"Prologix GPIB-USB``        proves the controller is there
                              ``Controller version``
                              ``6.107\\r\\n"``
``b"++addr 22\\n"``           (nothing)                      address instrument 22; sent only when
                                                             the address changes
``b"TRIG SGL\\n"``            (nothing)                      data: the instrument receives
                                                             ``TRIG SGL`` + LF, EOI on the LF
``b"++read eoi\\n"``          ``b" 9.500000123E-02\\r\\n"``  address it to talk, pass its bytes on
                                                             until EOI
``b"++trg\\n"``               (nothing)                      Group Execute Trigger (GET) to the
                                                             addressed instrument
``b"++trg 22 23\\n"``         (nothing)                      GET to several instruments at once
``b"++clr\\n"``               (nothing)                      Selected Device Clear (SDC)
============================  =============================  =======================================

The open sequence is the first eight rows, in that order; the driver then
checks that the ``++ver`` answer starts with ``Prologix``.

Escaping data
~~~~~~~~~~~~~
An unescaped CR or LF ends a message: the controller drops it, appends the
``++eos`` terminator (LF) and sends the message with EOI; a line starting
with an unescaped ``++`` is a controller command. So inside data sent to an
instrument the bytes CR (0x0D), LF (0x0A), ESC (0x1B) and ``+`` (0x2B) must
each be preceded by ESC (0x1B)::

    b"FUNC DCV,+1\\n"   ->   b"FUNC DCV,\\x1b+1\\n"

:meth:`PrologixGpib.write` takes what the driver would send on a plain line
(``command + terminator``), removes one trailing terminator (LF, CR LF or
CR), escapes the rest and ends the line with a plain LF. What the instrument
receives is therefore the command, LF, EOI on the LF — whatever terminator
the driver used.

Reading
~~~~~~~
``++read eoi`` passes the instrument's bytes on unchanged and sends nothing
when the instrument stays silent, so a driver finds the end of an answer by
the instrument's own terminator and a silent instrument ends in the driver's
:class:`~gausslab.hardware.errors.InstrumentTimeout`. One ``++read`` is sent
per line read: every answer must be one line. The controller waits at most
``read_tmo_ms`` for each byte, so an instrument must start answering within
that time (a 3458A reading at NPLC 50 with autozero at 50 Hz takes 2 s; the
controller's maximum is 3000 ms); while it waits, the controller handles
nothing else (as we understand it, and as the virtual lab models it), so
commands sent meanwhile are carried out afterwards.
:meth:`PrologixGpib.clear_input` discards bytes the controller has already
passed on; it does not touch an answer still inside the instrument (that
would take ``++clr``, which also aborts a measurement in progress).

Several instruments share one adapter (and one serial port): each
``PrologixGpib`` names its address, and the adapter sends ``++addr`` only
when it differs from the last one sent. Each operation (address + data) is
atomic under a lock; a query is two operations, so one thread at a time
should drive the instruments of one adapter. The serial port is closed when
the last ``PrologixGpib`` of the adapter is closed.
"""

from __future__ import annotations

import logging
import threading

from gausslab.hardware.errors import InstrumentError, InstrumentTimeout, MalformedResponse
from gausslab.hardware.transport import Transport

log = logging.getLogger(__name__)

ESC = 0x1B
#: bytes that must be escaped with ESC inside data sent to an instrument
ESCAPED = frozenset(b"\r\n\x1b+")
#: line end of everything the driver sends to the controller
LINE_END = b"\n"
#: GPIB primary addresses (0-30; 31 is the bus's "untalk/unlisten")
ADDRESSES = range(31)
#: the controller's own ``++read_tmo_ms`` limits
READ_TIMEOUT_MS = (1, 3000)


def escape(data: bytes) -> bytes:
    """Prefix every CR, LF, ESC and ``+`` in ``data`` with ESC (0x1B)."""
    out = bytearray()
    for byte in data:
        if byte in ESCAPED:
            out.append(ESC)
        out.append(byte)
    return bytes(out)


def _strip_terminator(data: bytes) -> bytes:
    for terminator in (b"\r\n", b"\n", b"\r"):
        if data.endswith(terminator):
            return data[: -len(terminator)]
    return data


class PrologixAdapter:
    """A Prologix GPIB-USB controller on a serial transport, configured on construction.

    Parameters
    ----------
    transport : the serial link to the controller (its USB virtual COM port);
        the adapter owns it from now on and closes it (also when opening fails).
    read_timeout_ms : the controller's wait for each byte on ``++read`` in ms
        (1-3000); longer than the slowest reading of any instrument on the bus.
    name : used in error messages, e.g. ``"Prologix /dev/ttyUSB0"``.
    timeout : wall seconds to wait for the ``++ver`` answer.
    """

    def __init__(
        self,
        transport: Transport,
        *,
        read_timeout_ms: int = 1000,
        name: str = "Prologix",
        timeout: float = 1.0,
    ) -> None:
        low, high = READ_TIMEOUT_MS
        if not (isinstance(read_timeout_ms, int) and low <= read_timeout_ms <= high):
            raise ValueError(
                f"read_timeout_ms must be an integer {low}-{high} ms, got {read_timeout_ms!r}"
            )
        self.transport = transport
        self.read_timeout_ms = read_timeout_ms
        self.name = name
        self.timeout = timeout
        self._lock = threading.RLock()
        self._address: int | None = None  # last ++addr sent; None: unknown
        self._users: set[int] = set()
        self._closed = False
        try:
            #: the ``++ver`` answer, e.g. "Prologix GPIB-USB Controller version 6.107"
            self.version = self._configure()
        except BaseException:
            # The adapter owns the port from here on: do not leave it open (and locked).
            self.close()
            raise

    def _configure(self) -> str:
        for command in (
            "++savecfg 0",
            "++mode 1",
            "++auto 0",
            "++eoi 1",
            "++eos 2",
            "++eot_enable 0",
            f"++read_tmo_ms {self.read_timeout_ms}",
        ):
            self._command(command)
        self.transport.clear_input()
        self._command("++ver")
        try:
            line = self.transport.read_line(self.timeout, LINE_END)
        except InstrumentTimeout as exc:
            raise InstrumentTimeout(
                f"{self.name}: no answer to '++ver' within {self.timeout:g} s"
                f" (received {exc.received!r}): is a Prologix controller on this port?",
                exc.received,
            ) from exc
        version = line.decode("ascii", "replace").strip()
        if not version.startswith("Prologix"):
            raise MalformedResponse(f"{self.name}: unexpected answer {line!r} to '++ver'", line)
        return version

    def _command(self, command: str) -> None:
        self.transport.write(command.encode("ascii") + LINE_END)

    def _select(self, address: int) -> None:
        if self._address != address:
            # Unknown until the write succeeds: a failed write may have half-arrived.
            self._address = None
            self._command(f"++addr {address}")
            self._address = address

    # -- operations on one address (used by PrologixGpib) --------------------------
    def write_to(self, address: int, data: bytes) -> None:
        """Send ``data`` (one message, its terminator optional) to instrument ``address``."""
        with self._lock:
            self._select(address)
            self.transport.write(escape(_strip_terminator(data)) + LINE_END)

    def read_line_from(self, address: int, timeout: float, terminator: bytes = b"\n") -> bytes:
        """Address instrument ``address`` to talk and return its next line (with terminator)."""
        with self._lock:
            self._select(address)
            self._command("++read eoi")
            try:
                return self.transport.read_line(timeout, terminator)
            except InstrumentTimeout as exc:
                raise InstrumentTimeout(
                    f"{self.name}: GPIB {address} sent no complete line within {timeout:g} s"
                    f" (received {exc.received!r})",
                    exc.received,
                ) from exc

    def trigger(self, *addresses: int) -> None:
        """Send Group Execute Trigger to ``addresses`` at once (``++trg 22 23``)."""
        if not addresses:
            raise ValueError("trigger needs at least one GPIB address")
        if len(addresses) > 15:
            raise ValueError(f"++trg takes at most 15 addresses, got {len(addresses)}")
        for address in addresses:
            _check_address(address)
        with self._lock:
            # Whether the listed addresses leave the controller's own address alone is not
            # documented: send ++addr again before the next exchange.
            self._address = None
            self._command("++trg " + " ".join(str(a) for a in addresses))

    def trigger_one(self, address: int) -> None:
        """Send Group Execute Trigger to instrument ``address`` (``++trg``)."""
        with self._lock:
            self._select(address)
            self._command("++trg")

    def device_clear(self, address: int) -> None:
        """Send Selected Device Clear to instrument ``address`` (``++clr``)."""
        with self._lock:
            self._select(address)
            self._command("++clr")

    def clear_input(self) -> None:
        """Discard bytes the controller passed on but nobody has read."""
        with self._lock:
            self.transport.clear_input()

    # -- sharing ---------------------------------------------------------------------
    def _attach(self, address: int) -> None:
        _check_address(address)
        with self._lock:
            if self._closed:
                raise InstrumentError(f"{self.name} is closed")
            if address in self._users:
                raise ValueError(f"{self.name}: GPIB address {address} is already in use")
            self._users.add(address)

    def _detach(self, address: int) -> None:
        with self._lock:
            self._users.discard(address)
            if not self._users:
                self.close()

    def close(self) -> None:
        """Release the serial port; never raises."""
        with self._lock:
            if not self._closed:
                self._closed = True
                self.transport.close()


def _check_address(address: int) -> None:
    if not (isinstance(address, int) and address in ADDRESSES):
        raise ValueError(f"GPIB primary address must be an integer 0-30, got {address!r}")


class PrologixGpib:
    """One GPIB instrument behind a :class:`PrologixAdapter`, as a :class:`Transport`.

    Parameters
    ----------
    adapter : the (shared) controller.
    address : the instrument's GPIB primary address, 0-30.
    """

    def __init__(self, adapter: PrologixAdapter, address: int) -> None:
        adapter._attach(address)
        self.adapter = adapter
        self.address = address
        self._closed = False

    def write(self, data: bytes) -> None:
        self.adapter.write_to(self.address, data)

    def read_line(self, timeout: float, terminator: bytes = b"\n") -> bytes:
        return self.adapter.read_line_from(self.address, timeout, terminator)

    def clear_input(self) -> None:
        self.adapter.clear_input()

    def trigger(self) -> None:
        """Send Group Execute Trigger to this instrument."""
        self.adapter.trigger_one(self.address)

    def device_clear(self) -> None:
        """Send Selected Device Clear to this instrument (clears its output, aborts a reading)."""
        self.adapter.device_clear(self.address)

    def close(self) -> None:
        """Leave the bus; the last instrument to leave closes the serial port. Never raises."""
        if not self._closed:
            self._closed = True
            try:
                self.adapter._detach(self.address)
            except Exception as exc:  # noqa: BLE001 - closing must not mask the original fault
                log.debug("closing GPIB %s on %s failed: %s", self.address, self.adapter.name, exc)
