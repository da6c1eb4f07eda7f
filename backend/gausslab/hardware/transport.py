"""Byte transports injected into the instrument drivers.

A driver only knows the :class:`Transport` protocol, so the same driver runs
on a real serial port, on a virtual-lab pseudo-terminal, on a serial port
behind a TCP serial server (``socket://``, ``rfc2217://``), or wrapped in a
:class:`RecordingTransport` that logs every byte for protocol tests and
debugging.
"""

from __future__ import annotations

import logging
import termios
import time
from typing import Literal, Protocol

import serial

from gausslab.hardware.errors import InstrumentError, InstrumentTimeout

log = logging.getLogger(__name__)

# What a failing port raises: pyserial's own errors, the OS's, and termios.error (not an
# OSError), e.g. from tcflush on a port whose other end hung up (an unplugged USB adapter).
_PORT_ERRORS = (serial.SerialException, OSError, termios.error)


class Transport(Protocol):
    """A byte stream to one instrument."""

    def write(self, data: bytes) -> None:
        """Send ``data`` as is."""
        ...

    def read_line(self, timeout: float, terminator: bytes = b"\n") -> bytes:
        """Return the next line including ``terminator``; wait at most ``timeout`` wall s."""
        ...

    def clear_input(self) -> None:
        """Discard everything received but not yet read."""
        ...

    def close(self) -> None:
        """Release the port; never raises."""
        ...


def is_url(port: str) -> bool:
    """True for a pyserial URL (``scheme://...``), False for a device path."""
    return "://" in port


class SerialTransport:
    """A serial port (real RS-232/USB adapter, a virtual-lab pty, or a pyserial URL).

    Parameters
    ----------
    port : device path, e.g. ``/dev/ttyUSB0`` or ``/dev/pts/7``, or a pyserial URL
        opened with :func:`serial.serial_for_url`: ``socket://host:port`` (a raw
        TCP serial server, e.g. a Moxa NPort or ``ser2net``),
        ``rfc2217://host:port`` (Telnet COM-port control), ``loop://``.
    baudrate : bits per second (ignored by ptys and ``socket://``, required by
        real ports and forwarded by ``rfc2217://``).
    exclusive : lock the port (flock) so two processes cannot drive the same
        instrument at once. Applies to device paths only: a URL is not a local
        device (a TCP serial server decides itself whom it serves).
    name : the instrument on the port, for error messages.
    """

    # pyserial reconfigures the port (tcsetattr) whenever its timeout changes,
    # so read_line polls with a fixed short timeout and keeps its own deadline.
    _POLL_S = 0.02

    def __init__(self, port: str, baudrate: int = 9600, *, exclusive: bool = True,
                 name: str | None = None) -> None:
        self.port = port
        # Errors name the instrument as well as the port: "34401A X on /dev/ttyUSB1".
        self.label = f"{name} on {port}" if name else port
        try:
            if is_url(port):
                self._serial = serial.serial_for_url(
                    port, baudrate, timeout=self._POLL_S, write_timeout=2.0
                )
            else:
                self._serial = serial.Serial(
                    port, baudrate, timeout=self._POLL_S, write_timeout=2.0, exclusive=exclusive
                )
        except (*_PORT_ERRORS, ValueError) as exc:
            # ValueError: a URL with an unknown scheme or malformed host:port.
            raise InstrumentError(f"cannot open serial port {self.label}: {exc}") from exc
        # Bytes after the last terminator are kept for the next read_line, so a
        # timeout in the middle of a line does not corrupt the following one.
        self._buffer = bytearray()

    def write(self, data: bytes) -> None:
        try:
            self._serial.write(data)
            self._serial.flush()
        except _PORT_ERRORS as exc:
            raise InstrumentError(f"write to {self.label} failed: {exc}") from exc

    def read_line(self, timeout: float, terminator: bytes = b"\n") -> bytes:
        deadline = time.monotonic() + timeout
        while True:
            end = self._buffer.find(terminator)
            if end >= 0:
                end += len(terminator)
                line = bytes(self._buffer[:end])
                del self._buffer[:end]
                return line
            if time.monotonic() >= deadline:
                received = bytes(self._buffer)
                raise InstrumentTimeout(
                    f"no complete line from {self.label} within {timeout:g} s"
                    f" (received {received!r})",
                    received,
                )
            try:
                self._buffer += self._serial.read(self._serial.in_waiting or 1)
            except _PORT_ERRORS as exc:
                raise InstrumentError(f"read from {self.label} failed: {exc}") from exc

    def clear_input(self) -> None:
        self._buffer.clear()
        try:
            self._serial.reset_input_buffer()
        except _PORT_ERRORS as exc:
            raise InstrumentError(f"clearing input of {self.label} failed: {exc}") from exc

    def close(self) -> None:
        try:
            self._serial.close()
        except Exception as exc:  # noqa: BLE001 - closing must not mask the original fault
            log.debug("closing %s failed: %s", self.port, exc)


class RecordingTransport:
    """Wrap a transport and log every byte written and every line read.

    ``log`` holds ``("write", bytes)`` and ``("read", bytes)`` entries in order.
    """

    def __init__(self, inner: Transport) -> None:
        self.inner = inner
        self.log: list[tuple[Literal["write", "read"], bytes]] = []

    @property
    def written(self) -> bytes:
        """All bytes written so far, concatenated."""
        return b"".join(data for kind, data in self.log if kind == "write")

    def write(self, data: bytes) -> None:
        self.log.append(("write", data))
        self.inner.write(data)

    def read_line(self, timeout: float, terminator: bytes = b"\n") -> bytes:
        line = self.inner.read_line(timeout, terminator)
        self.log.append(("read", line))
        return line

    def clear_input(self) -> None:
        self.inner.clear_input()

    def close(self) -> None:
        self.inner.close()
