"""Exceptions raised by transports and instrument drivers.

Catch :class:`InstrumentError` to handle every hardware fault in one place
(the acquisition then puts the station in its safe state).
"""

from __future__ import annotations


class InstrumentError(Exception):
    """A hardware fault: port failure, timeout, malformed or rejected exchange."""


class InstrumentTimeout(InstrumentError, TimeoutError):
    """Nothing (or only part of a line) arrived within the timeout.

    ``received`` holds the bytes that did arrive, so the message can say
    whether the instrument was silent or cut off mid-line.
    """

    def __init__(self, message: str, received: bytes = b"") -> None:
        super().__init__(message)
        self.received = received


class MalformedResponse(InstrumentError):
    """A line arrived that does not follow the instrument's protocol."""

    def __init__(self, message: str, line: bytes) -> None:
        super().__init__(message)
        self.line = line


class InstrumentRejected(InstrumentError):
    """The instrument reported an error for a command (e.g. SCPI ``-222``)."""

    def __init__(self, message: str, code: int, description: str) -> None:
        super().__init__(message)
        self.code = code
        self.description = description
