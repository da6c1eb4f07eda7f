"""The coil system's parameters a solve uses.

:func:`coil_parameters` takes each coil constant (with its standard uncertainty) and each
angle between the coil axes from the first source that has it: the run's parameters, the
coil system's calibrated parameter set in force, or its approximate constants and 90°;
:class:`CoilParameters` holds them with notes on where they came from. Also here: the
coil axes and angle keys, and the check that a parameter is a finite positive number.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from gausslab.runs.models import Run

COIL_AXES = ("X", "Y", "Z")
#: the coil-system angles a magnetometer calibration uses, α_XY, α_XZ, α_YZ
ANGLE_KEYS = ("XY", "XZ", "YZ")
#: relative standard uncertainty of a coil constant given without one (calibrated or
#: approximate), used only to size the orthogonality residual test
ASSUMED_CONSTANT_RELATIVE_U = 1e-4


@dataclass(frozen=True)
class CoilParameters:
    """Coil constants (and angles) a solve uses, and where they came from."""

    constants_nt_per_a: dict[str, float]
    constants_u_nt_per_a: dict[str, float]
    angles_deg: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    #: the coil system's calibrated parameter set the values came from, if any
    parameter_set_version: int | None = None

    def details(self) -> dict[str, Any]:
        out: dict[str, Any] = {"constants_nt_per_a": self.constants_nt_per_a}
        if self.angles_deg:
            out["angles_deg"] = self.angles_deg
        if self.parameter_set_version is not None:
            out["parameter_set_version"] = self.parameter_set_version
        return out | {"notes": list(self.notes)}


def _positive(name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return number


def coil_parameters(run: Run, axes: Sequence[str], *, with_angles: bool = False
                    ) -> CoilParameters:
    """The constants and angles a solve uses, each from the first source that has it: the
    run's parameters (``constants_nt_per_a``, optionally with ``constants_u_nt_per_a``;
    ``angles_deg``), then the coil system's parameter set in force (the newest version,
    with its standard uncertainties), then the coil system's approximate constants and
    90°; notes say where each came from."""
    given = run.parameters.get("constants_nt_per_a") or {}
    given_u = run.parameters.get("constants_u_nt_per_a") or {}
    calibrated = run.coil_system.current_parameters
    in_set = calibrated.constants if calibrated is not None else {}
    set_angles = calibrated.angles if calibrated is not None else {}
    constants, u, notes, approximate, from_set = {}, {}, [], [], []
    for name in axes:
        if name in given:
            constants[name] = _positive(f"constants_nt_per_a.{name}", given[name])
            u[name] = (_positive(f"constants_u_nt_per_a.{name}", given_u[name])
                       if name in given_u else ASSUMED_CONSTANT_RELATIVE_U * constants[name])
        elif name in in_set:
            what = f"parameter set version {calibrated.version}: constant of axis {name}"
            constants[name] = _positive(what, in_set[name]["value"])
            u[name] = _positive(f"{what} (standard uncertainty)",
                                in_set[name]["standard_uncertainty"])
            from_set.append(name)
        else:
            axis = run.coil_system.axis(name)
            if axis is None:
                raise ValueError(f"coil system {run.coil_system.name!r} has no axis {name!r}")
            constants[name] = _positive(f"approximate constant of axis {name}",
                                        axis.approx_constant_nt_per_a)
            u[name] = ASSUMED_CONSTANT_RELATIVE_U * constants[name]
            approximate.append(name)
    if from_set:
        notes.append(f"coil constants of axis {', '.join(from_set)}: from parameter set "
                     f"version {calibrated.version}")
    if approximate:
        notes.append(f"coil constants of axis {', '.join(approximate)}: the coil system's "
                     "approximate constants (neither the run's parameters nor a calibrated "
                     "parameter set carry them)")
    angles: dict[str, float] = {}
    angles_from_set: list[str] = []
    if with_angles:
        given_angles = run.parameters.get("angles_deg") or {}
        missing = []
        for key in ANGLE_KEYS:
            if key in given_angles:
                angles[key] = _positive(f"angles_deg.{key}", given_angles[key])
            elif key in set_angles:
                angles[key] = _positive(f"parameter set version {calibrated.version}: angle "
                                        f"{key}", set_angles[key]["value"])
                angles_from_set.append(key)
            else:
                angles[key] = 90.0
                missing.append(key)
        if angles_from_set:
            notes.append(f"coil axis angles {', '.join(angles_from_set)}: from parameter set "
                         f"version {calibrated.version}")
        if missing:
            notes.append(f"coil axis angles {', '.join(missing)}: taken as 90° (neither the "
                         "run's parameters nor a calibrated parameter set carry them)")
    used_set = bool(from_set or angles_from_set)
    return CoilParameters(constants, u, angles, tuple(notes),
                          calibrated.version if used_set else None)
