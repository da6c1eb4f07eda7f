"""Coil current measured as the voltage over a calibrated shunt resistor.

A :class:`ShuntAmmeter` turns the reading of any :class:`Voltmeter` (the
drivers :class:`~gausslab.hardware.hp3458a.HP3458A` and
:class:`~gausslab.hardware.agilent34401a.Agilent34401A`) into the coil
current ``I = V / R``. The shunt's value ``R`` and its standard uncertainty
``u(R)`` come from the shunt's calibration certificate (the instrument record);
:meth:`ShuntAmmeter.u_current_from_resistance_a` gives the contribution of
``u(R)`` to the standard uncertainty of a current, for the GUM budget.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

from gausslab.hardware.errors import InstrumentError


class InputOverload(InstrumentError):
    """A voltmeter reported an overload: the input is beyond its range.

    ``reading`` is the overload value the instrument sent (e.g. ``9.9E37``).
    """

    def __init__(self, message: str, reading: float) -> None:
        super().__init__(message)
        self.reading = reading


@runtime_checkable
class Voltmeter(Protocol):
    """A DC voltmeter configured for the shunt voltage."""

    name: str

    def read_voltage_v(self) -> float:
        """Trigger one reading and return the DC voltage in V.

        Raises :class:`InputOverload` when the input is beyond the range and
        :class:`~gausslab.hardware.errors.InstrumentError` for any other fault.
        """
        ...

    def close(self) -> None:
        """Release the transport."""
        ...


class ShuntAmmeter:
    """A voltmeter across a shunt resistor, measuring current in A.

    Parameters
    ----------
    voltmeter : measures the voltage over the shunt (four-terminal: at the
        shunt's potential terminals).
    resistance_ohm : the shunt's calibrated resistance R in Ω (> 0).
    u_resistance_ohm : standard uncertainty u(R) of that value in Ω (≥ 0).
    name : used in messages, e.g. ``"shunt X"``.
    """

    def __init__(
        self,
        voltmeter: Voltmeter,
        resistance_ohm: float,
        u_resistance_ohm: float,
        name: str = "shunt ammeter",
    ) -> None:
        resistance_ohm = float(resistance_ohm)
        u_resistance_ohm = float(u_resistance_ohm)
        if not (math.isfinite(resistance_ohm) and resistance_ohm > 0):
            raise ValueError(f"{name}: resistance_ohm must be > 0 Ω, got {resistance_ohm!r}")
        if not (math.isfinite(u_resistance_ohm) and u_resistance_ohm >= 0):
            raise ValueError(f"{name}: u_resistance_ohm must be ≥ 0 Ω, got {u_resistance_ohm!r}")
        self.voltmeter = voltmeter
        self.resistance_ohm = resistance_ohm
        self.u_resistance_ohm = u_resistance_ohm
        self.name = name

    def current_from_voltage_a(self, voltage_v: float) -> float:
        """The current in A that drops ``voltage_v`` (V) over the shunt: V / R."""
        return voltage_v / self.resistance_ohm

    def read_current_a(self) -> float:
        """Measure the coil current in A (one triggered voltmeter reading)."""
        return self.current_from_voltage_a(self.voltmeter.read_voltage_v())

    @property
    def current_a(self) -> float:
        """Measure the coil current in A (one triggered voltmeter reading)."""
        return self.read_current_a()

    @property
    def relative_u_resistance(self) -> float:
        """u(R)/R, dimensionless."""
        return self.u_resistance_ohm / self.resistance_ohm

    def u_current_from_resistance_a(self, current_a: float) -> float:
        """Standard uncertainty in A that u(R) contributes to the current ``current_a`` (A).

        With I = V/R the sensitivity coefficient is ∂I/∂R = −V/R² = −I/R, so the
        contribution is |I|·u(R)/R. The voltmeter's own uncertainty is not included.
        """
        return abs(current_a) * self.relative_u_resistance

    def close(self) -> None:
        """Release the voltmeter's transport."""
        self.voltmeter.close()
