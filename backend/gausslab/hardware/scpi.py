"""SCPI over a line transport, with PyMeasure-style declared properties.

A driver declares its protocol as class attributes::

    current_a = measurement("MEAS:CURR?", "Measure the output current in A.", get_process=float)
    output_enabled = control("OUTP?", "OUTP {}", "Control the output (bool).", ...)

so the command strings are visible in one place and the exact bytes follow
from them: ``command.encode("ascii") + b"\\n"`` out, one LF-terminated line back.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from gausslab.hardware.errors import InstrumentRejected, InstrumentTimeout, MalformedResponse
from gausslab.hardware.transport import Transport

TERMINATOR = b"\n"
_ERROR = re.compile(r'([+-]?\d+),"(.*)"')


class ScpiInstrument:
    """An SCPI instrument on an LF-terminated line transport.

    Parameters
    ----------
    transport : the byte link.
    name : used in error messages, e.g. ``"current source X"``.
    timeout : wall seconds to wait for each response.
    """

    def __init__(self, transport: Transport, *, name: str, timeout: float = 1.0) -> None:
        self.transport = transport
        self.name = name
        self.timeout = timeout

    def write(self, command: str) -> None:
        """Send one command (the LF terminator is added)."""
        self.transport.write(command.encode("ascii") + TERMINATOR)

    def ask(self, command: str) -> str:
        """Send a query and return its response line without terminator."""
        # Drop a late answer to an earlier, timed-out query so that responses
        # cannot get out of step with queries.
        self.transport.clear_input()
        self.write(command)
        try:
            line = self.transport.read_line(self.timeout, TERMINATOR)
        except InstrumentTimeout as exc:
            raise InstrumentTimeout(
                f"{self.name}: no response to {command!r} within {self.timeout:g} s"
                f" (received {exc.received!r})",
                exc.received,
            ) from exc
        try:
            return line.decode("ascii").rstrip("\r\n")
        except UnicodeDecodeError:
            raise MalformedResponse(
                f"{self.name}: non-ASCII response {line!r} to {command!r}", line
            ) from None

    def next_error(self) -> tuple[int, str]:
        """Pop the oldest entry of the error queue: ``(0, "No error")`` when empty."""
        response = self.ask("SYST:ERR?")
        match = _ERROR.fullmatch(response)
        if match is None:
            raise MalformedResponse(
                f"{self.name}: unexpected response {response!r} to 'SYST:ERR?'",
                response.encode("ascii"),
            )
        return int(match.group(1)), match.group(2)

    def check_errors(self, after: str = "") -> None:
        """Raise :class:`InstrumentRejected` if the error queue is not empty."""
        code, description = self.next_error()
        if code != 0:
            context = f" after {after!r}" if after else ""
            raise InstrumentRejected(
                f"{self.name} reported error {code},{description!r}{context}", code, description
            )


def measurement(
    get_command: str, docstring: str, *, get_process: Callable[[str], Any] = str
) -> property:
    """A read-only property that sends ``get_command`` and processes the response."""

    def fget(self: ScpiInstrument) -> Any:
        response = self.ask(get_command)
        try:
            return get_process(response)
        except ValueError:
            raise MalformedResponse(
                f"{self.name}: unexpected response {response!r} to {get_command!r}",
                response.encode("ascii"),
            ) from None

    return property(fget, doc=docstring)


def control(
    get_command: str,
    set_command: str,
    docstring: str,
    *,
    get_process: Callable[[str], Any] = str,
    set_process: Callable[[Any], Any] = lambda value: value,
    validator: Callable[[Any, Any], Any] | None = None,
    check_set_errors: bool = True,
) -> property:
    """A read-write property: ``get_command`` to read, ``set_command.format(value)`` to set.

    ``validator(instrument, value)`` runs before anything is sent and raises
    ``ValueError`` to refuse. With ``check_set_errors`` the error queue is read
    after each set, which also proves the instrument heard the command.
    """
    getter = measurement(get_command, docstring, get_process=get_process)

    def fset(self: ScpiInstrument, value: Any) -> None:
        if validator is not None:
            value = validator(self, value)
        command = set_command.format(set_process(value))
        self.write(command)
        if check_set_errors:
            self.check_errors(after=command)

    return property(getter.fget, fset, doc=docstring)
