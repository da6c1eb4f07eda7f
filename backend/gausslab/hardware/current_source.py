"""Driver for an SCPI DC current source feeding one coil axis.

Protocol (9600 8N1 serial, every message ASCII terminated by LF ``\\n``)
---------------------------------------------------------------------
=============================  =====================================  ==================================
driver writes                  instrument answers                     meaning
=============================  =====================================  ==================================
``b"*IDN?\\n"``                 ``b"GAUSSLAB,VCS-2A,SIM-X,0.1.0\\n"``    identification
``b"SOUR:CURR 0.950000\\n"``    (nothing)                              set current in A, 6 decimals
``b"SOUR:CURR?\\n"``            ``b"+9.50000E-01\\n"``                   setpoint in A
``b"OUTP ON\\n"``               (nothing)                              output on (``OUTP OFF``: off)
``b"OUTP?\\n"``                 ``b"1\\n"`` or ``b"0\\n"``                output state
``b"MEAS:CURR?\\n"``            ``b"+9.50012E-01\\n"``                   measured output current in A
``b"SYST:ERR?\\n"``             ``b'0,"No error"\\n'``                   pop the error queue
=============================  =====================================  ==================================

Errors the instrument queues: ``-222,"Data out of range"`` (setpoint beyond
its compliance), ``-113,"Undefined header"``, ``-104,"Data type error"``.
Every set is followed by ``SYST:ERR?``: a set command has no answer, so this
is how the driver learns the instrument heard and accepted it.

The driver also enforces a **software current limit** (``max_current_a``, from
the coil's rating) before anything is sent.
"""

from __future__ import annotations

import logging
import math

from gausslab.hardware.scpi import ScpiInstrument, control, measurement
from gausslab.hardware.transport import Transport

log = logging.getLogger(__name__)


def safe_state(source) -> bool:
    """Set ``source`` to 0 A, then switch its output off; never raises.

    Returns True when both commands were confirmed. Called from ``finally`` blocks, so a
    fault here is logged, not raised, and the second command is tried even if the first
    failed. Any source with ``current_setpoint_a``, ``output_enabled`` and ``name`` will do.
    """
    ok = True
    # Zero the current before opening the output: breaking an energised
    # coil circuit would induce a voltage spike.
    for attribute, value in (("current_setpoint_a", 0.0), ("output_enabled", False)):
        try:
            setattr(source, attribute, value)
        except Exception as exc:  # noqa: BLE001 - must not raise from a finally block
            log.error("%s: safe state: setting %s failed: %s", source.name, attribute, exc)
            ok = False
    return ok


def _parse_bool(response: str) -> bool:
    if response not in ("0", "1"):
        raise ValueError(response)
    return response == "1"


def _within_limit(source: ScpiCurrentSource, current_a: float) -> float:
    current_a = float(current_a)
    if not math.isfinite(current_a) or abs(current_a) > source.max_current_a:
        raise ValueError(
            f"{source.name}: {current_a!r} A refused, beyond the software current limit"
            f" of ±{source.max_current_a:g} A (max_current_a)"
        )
    return current_a


class ScpiCurrentSource(ScpiInstrument):
    """A DC current source driving one coil axis.

    Parameters
    ----------
    transport : the serial link.
    max_current_a : software limit in A; larger setpoints raise ``ValueError``
        and send nothing.
    name : e.g. ``"current source X"`` (used in messages).
    timeout : wall seconds to wait for each response.
    """

    def __init__(
        self,
        transport: Transport,
        *,
        max_current_a: float,
        name: str = "current source",
        timeout: float = 1.0,
    ) -> None:
        if not max_current_a > 0:
            raise ValueError(f"max_current_a must be > 0 A, got {max_current_a!r}")
        super().__init__(transport, name=name, timeout=timeout)
        self.max_current_a = float(max_current_a)

    id = measurement("*IDN?", "Get the identification string.")

    current_setpoint_a = control(
        "SOUR:CURR?",
        "SOUR:CURR {:.6f}",
        "Control the current setpoint in A (within ±max_current_a).",
        get_process=float,
        validator=_within_limit,
    )

    output_enabled = control(
        "OUTP?",
        "OUTP {}",
        "Control whether the output is on (bool).",
        get_process=_parse_bool,
        set_process=lambda on: "ON" if on else "OFF",
    )

    current_a = measurement("MEAS:CURR?", "Measure the output current in A.", get_process=float)

    def safe_state(self) -> bool:
        """Set 0 A, then switch the output off; never raises (see :func:`safe_state`)."""
        return safe_state(self)

    def close(self) -> None:
        """Release the serial port."""
        self.transport.close()
