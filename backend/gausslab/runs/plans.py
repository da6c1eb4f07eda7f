"""Excitation plans: the steps of each procedure, drafted from the thesis's templates and the
coil system's approximate parameters, and validated before anything is energised.

A plan is a list of :class:`PlannedStep`, each holding the current of every energised axis;
axes not named carry 0 A. Zero steps between excitations give the ambient field.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from gausslab.hardware.gsm19 import RANGE_NT

#: the ambient field assumed for the range check when the site's vector is not known, nT
ASSUMED_AMBIENT_NT = 50_000.0
#: the magnetometer needs this margin inside its range, nT
RANGE_MARGIN_NT = 1_000.0


@dataclass(frozen=True)
class PlannedStep:
    repetition: int
    currents_a: Mapping[str, float] = field(default_factory=dict)  # A per axis; others 0 A

    def current(self, axis: str) -> float:
        return float(self.currents_a.get(axis, 0.0))

    @property
    def is_zero(self) -> bool:
        return all(c == 0.0 for c in self.currents_a.values())


def current_channel(axis: str, n_axes: int) -> str:
    """The sample channel of an axis's measured current: ``current_a`` when the run drives
    one axis, else ``current_X_a`` per axis."""
    return "current_a" if n_axes == 1 else f"current_{axis}_a"


def first_step_of(plan: Sequence[PlannedStep], repetition: int) -> int:
    """Index in ``plan`` where ``repetition`` starts (``len(plan)`` when past the end)."""
    return next((i for i, s in enumerate(plan) if s.repetition >= repetition), len(plan))


def coil_constant(*, axis: str, current_a: float, repetitions: int) -> list[PlannedStep]:
    """Thesis Table 8: zero, +I, −I per repetition, then a closing zero (labelled with the
    last repetition), so that every excitation has ambient readings before and after it."""
    steps = [
        PlannedStep(rep, {axis: sign * current_a})
        for rep in range(repetitions)
        for sign in (0.0, 1.0, -1.0)
    ]
    return [*steps, PlannedStep(repetitions - 1, {axis: 0.0})]


def orthogonality(*, axes: tuple[str, str], combinations_a: Sequence[tuple[float, float]],
                  repetitions: int) -> list[PlannedStep]:
    """Thesis Tables 15–17: an opening zero, then per repetition every current combination of
    the two axes followed by a zero step (one sequence took 250 s at PTB)."""
    a, b = axes
    steps = [PlannedStep(0, {a: 0.0, b: 0.0})]
    for rep in range(repetitions):
        steps += [PlannedStep(rep, {a: ia, b: ib}) for ia, ib in combinations_a]
        steps.append(PlannedStep(rep, {a: 0.0, b: 0.0}))
    return steps


def polarity_combinations(current_a: tuple[float, float]) -> list[tuple[float, float]]:
    """The four polarity combinations (+,+), (+,−), (−,+), (−,−) of two current magnitudes."""
    ia, ib = current_a
    return [(ia, ib), (ia, -ib), (-ia, ib), (-ia, -ib)]


#: thesis Table 24: the applied field per coil axis in µT, seven excitations
TABLE_24_FIELDS_UT = [
    (25, -25, 0), (-25, 0, 25), (0, 25, -25), (25, -25, 25),
    (-25, 25, 0), (-25, 25, -25), (0, -25, 25),
]


def magnetometer(*, constants_nt_per_a: Mapping[str, float], field_ut: float = 25.0,
                 repetitions: int) -> list[PlannedStep]:
    """Thesis Table 24: seven field vectors of ±``field_ut`` per axis (currents from the coil
    constants), an opening zero and a zero after each sequence."""
    axes = ("X", "Y", "Z")
    scale = field_ut / 25.0
    zero = {axis: 0.0 for axis in axes}
    steps = [PlannedStep(0, zero)]
    for rep in range(repetitions):
        for fields in TABLE_24_FIELDS_UT:
            steps.append(PlannedStep(rep, {
                axis: round(scale * f * 1000.0 / constants_nt_per_a[axis], 6)
                for axis, f in zip(axes, fields)
            }))
        steps.append(PlannedStep(rep, zero))
    return steps


def ambient_survey(*, axes: Sequence[str], repetitions: int) -> list[PlannedStep]:
    """All coils at 0 A: ``repetitions`` steps of one dwell each (the survey's windows)."""
    return [PlannedStep(rep, {axis: 0.0 for axis in axes}) for rep in range(repetitions)]


#: the site frame an ambient vector is given in: x north, y east, z down
SITE_FRAME = ("north", "east", "down")
#: the first word of an axis orientation → (index in SITE_FRAME, sign)
_ORIENTATION_WORDS = {
    "n": (0, 1), "north": (0, 1), "s": (0, -1), "south": (0, -1),
    "e": (1, 1), "east": (1, 1), "w": (1, -1), "west": (1, -1),
    "vertical": (2, 1), "down": (2, 1), "d": (2, 1), "up": (2, -1), "u": (2, -1),
}
_AXIS_NAMES = {"X": (0, 1), "Y": (1, 1), "Z": (2, 1)}


def axis_direction(name: str, orientation: str) -> tuple[int, int] | None:
    """Where a coil axis's positive field points in the site frame (x north, y east, z
    down), as (index in :data:`SITE_FRAME`, sign); None when it cannot be told.

    The first word of the orientation decides when it names a direction: "N-S",
    "North-South", "north" → north; "E-W", "east" → east; "vertical", "down" → down; "S-N",
    "W-E", "up" the reverse (an axis points the way its orientation names first).
    Otherwise the axis name does: X north, Y east, Z down.
    """
    word = re.match(r"[a-z]+", orientation.strip().lower())
    if word and word.group() in _ORIENTATION_WORDS:
        return _ORIENTATION_WORDS[word.group()]
    return _AXIS_NAMES.get(name)


def ambient_vector_nt(*, magnitude_nt: float, inclination_deg: float,
                      declination_deg: float) -> tuple[float, float, float]:
    """The ambient field (north, east, down) in nT from its total field, inclination
    (positive downwards) and declination (positive east of north)."""
    inc, dec = math.radians(inclination_deg), math.radians(declination_deg)
    horizontal = magnitude_nt * math.cos(inc)
    return (horizontal * math.cos(dec), horizontal * math.sin(dec),
            magnitude_nt * math.sin(inc))


@dataclass(frozen=True)
class AxisLimits:
    name: str
    approx_constant_nt_per_a: float
    max_current_a: float
    resistance_ohm: float
    max_power_w: float | None = None
    #: where the axis points in the site frame (:func:`axis_direction`); None: unknown
    direction: tuple[int, int] | None = None


def validate(plan: Sequence[PlannedStep], axes: Mapping[str, AxisLimits], *,
             ambient_nt: float = ASSUMED_AMBIENT_NT,
             ambient_vector: tuple[float, float, float] | None = None) -> list[str]:
    """Reasons the plan must not run (empty: it may). Checked per step:

    - every axis named exists and its current is within its maximum;
    - the coil power I²R per axis within its ``max_power_w`` when it has one;
    - the total field stays inside the magnetometer's range less its margin. With the
      site's ``ambient_vector`` (north, east, down, nT) and every axis's direction known,
      the field |B_E + B_coil| is predicted (coil field from the approximate constants
      along each axis's direction, the axes taken as orthogonal) and checked against both
      bounds: a step that cancels the ambient field is refused as one that over-ranges.
      Otherwise the ambient field ``ambient_nt`` is taken in the worst direction and only
      the upper bound is checked.
    """
    problems: list[str] = []
    low, high = RANGE_NT[0] + RANGE_MARGIN_NT, RANGE_NT[1] - RANGE_MARGIN_NT
    vector = (ambient_vector if ambient_vector is not None
              and all(a.direction is not None for a in axes.values()) else None)
    for number, step in enumerate(plan, start=1):
        for axis, current in step.currents_a.items():
            limits = axes.get(axis)
            if limits is None:
                problems.append(f"step {number}: the coil system has no axis {axis!r}")
                continue
            if not math.isfinite(current) or abs(current) > limits.max_current_a:
                problems.append(
                    f"step {number}: {current:g} A on axis {axis} is above its maximum "
                    f"current ({limits.max_current_a:g} A)"
                )
            power = current * current * limits.resistance_ohm
            if limits.max_power_w is not None and power > limits.max_power_w:
                problems.append(
                    f"step {number}: {power:.1f} W in axis {axis} is above its power limit "
                    f"({limits.max_power_w:g} W)"
                )
        coil_nt = math.sqrt(sum(
            (axes[a].approx_constant_nt_per_a * c) ** 2
            for a, c in step.currents_a.items() if a in axes
        ))
        if vector is not None:
            total = list(vector)
            for a, c in step.currents_a.items():
                if a in axes:
                    index, sign = axes[a].direction
                    total[index] += sign * axes[a].approx_constant_nt_per_a * c
            total_nt = math.hypot(*total)
            if not low <= total_nt <= high:
                above = total_nt > high
                problems.append(
                    f"step {number}: the coil field of about {coil_nt:.0f} nT and the site's "
                    f"ambient field of {math.hypot(*vector):.0f} nT would total "
                    f"{total_nt:.0f} nT, "
                    + (f"above the magnetometer's {RANGE_NT[1]:.0f} nT less a "
                       f"{RANGE_MARGIN_NT:.0f} nT margin; lower the current" if above else
                       f"below the magnetometer's {RANGE_NT[0]:.0f} nT plus a "
                       f"{RANGE_MARGIN_NT:.0f} nT margin (the coil field cancels the ambient "
                       "field); change the current or its sign")
                )
        elif coil_nt + ambient_nt > high:
            problems.append(
                f"step {number}: the coil field of about {coil_nt:.0f} nT plus an ambient field "
                f"of {ambient_nt:.0f} nT could reach {coil_nt + ambient_nt:.0f} nT, above the "
                f"magnetometer's {RANGE_NT[1]:.0f} nT less a {RANGE_MARGIN_NT:.0f} nT margin; "
                "lower the current"
            )
    return problems
