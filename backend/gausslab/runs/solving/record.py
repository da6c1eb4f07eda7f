"""The record a solve reads and the result it stores.

:class:`StepRecord` gives a run's complete steps and, of each, the samples after its dead
band and their per-step means; :class:`Ambient` is the ambient field of the zero steps,
interpolated in time, with the drift between the zero steps around a stretch of steps
(which can exclude a repetition); :func:`_result` makes the
:class:`~gausslab.runs.models.Result` of a solve with its details made JSON-ready.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from gausslab import __version__
from gausslab.runs.models import Result, Run, RunStep, Sample, StepStatus
from gausslab.science.gum import StatedCoverage
from gausslab.science.timerecords import StepStatistics, segment_by_schedule, step_statistics


# -- the record: complete steps, samples after the dead band ------------------------------
class StepRecord:
    """The complete steps of a run and their samples, segmented by the step schedule.

    A sample belongs to step k when it was taken between ``started_at + dead_band_s`` and
    ``ended_at`` of the k-th complete step; readings in the dead band, and every reading of
    an abandoned step, are not used.
    """

    def __init__(self, session: Session, run: Run) -> None:
        self.session, self.run = session, run
        self.steps: list[RunStep] = [s for s in run.steps if s.status == StepStatus.complete]
        self.abandoned: list[RunStep] = [
            s for s in run.steps if s.status == StepStatus.abandoned
        ]
        if not self.steps:
            raise ValueError("the run recorded no complete steps"
                             + (f" ({len(self.abandoned)} abandoned)" if self.abandoned else ""))
        if run.parameters.get("dead_band_s") is None:
            raise ValueError("the run's parameters give no dead_band_s")
        self.dead_band_s = float(run.parameters["dead_band_s"])
        self.t0 = self.steps[0].started_at
        self.start_s = np.array([self.seconds(s.started_at) for s in self.steps])
        self.end_s = np.array([self.seconds(s.ended_at) for s in self.steps])
        self.repetition = np.array([s.repetition for s in self.steps], dtype=int)
        self._cache: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.steps)

    def seconds(self, t: datetime) -> float:
        return (t - self.t0).total_seconds()

    def time(self, seconds: float) -> datetime:
        return self.t0 + timedelta(seconds=float(seconds))

    def commanded(self, axes: Sequence[str]) -> np.ndarray:
        """Commanded current per step and axis in A, shape (n_steps, len(axes))."""
        def current(step: RunStep, axis: str) -> float:
            if step.currents is not None:
                return float(step.currents.get(axis, 0.0))
            return float(step.commanded_current_a or 0.0)  # a single-axis step
        return np.array([[current(s, a) for a in axes] for s in self.steps]).reshape(-1, len(axes))

    def samples(self, channel: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(time_s, value, step) of a channel's samples in the complete steps, in time order;
        ``step`` indexes :attr:`steps`, −1 in a dead band."""
        if channel not in self._cache:
            rows = self.session.execute(
                select(Sample.time, Sample.value)
                .where(Sample.run_id == self.run.id, Sample.channel == channel,
                       Sample.step.in_([s.index for s in self.steps]))
                .order_by(Sample.time)
            ).all()
            time_s = np.array([self.seconds(t) for t, _ in rows], dtype=float)
            values = np.array([v for _, v in rows], dtype=float)
            step = segment_by_schedule(time_s=time_s, step_start_s=self.start_s,
                                       step_end_s=self.end_s, dead_band_s=self.dead_band_s)
            self._cache[channel] = time_s, values, step
        return self._cache[channel]

    def means(self, channel: str, *, keep: np.ndarray | None = None) -> StepStatistics:
        """Per-step mean, spread, count and mean time of a channel (``keep``: samples to use)."""
        time_s, values, step = self.samples(channel)
        if keep is not None:
            step = np.where(keep, step, -1)
        return step_statistics(time_s=time_s, values=values, step_index=step,
                               n_steps=len(self.steps))

    def details(self, readings: StepStatistics) -> dict[str, Any]:
        """What the record looked like: readings per step, steps left out, abandoned steps."""
        return {
            "samples_per_step": readings.count.tolist(),
            "steps_without_readings": [self.steps[k].index
                                       for k in np.flatnonzero(readings.count == 0)],
            "abandoned_steps": [[s.index, s.note or ""] for s in self.abandoned],
        }

    def too_few(self, what: str) -> ValueError:
        return ValueError(
            f"{what}; the run has {len(self.steps)} complete step(s)"
            + (f" and {len(self.abandoned)} abandoned" if self.abandoned else "")
        )


@dataclass(frozen=True)
class Ambient:
    """The ambient field from the zero steps: interpolated at any time, and the drift
    within the zero steps around a stretch of steps."""

    time_s: np.ndarray
    field_nt: np.ndarray

    @classmethod
    def from_zero_steps(cls, readings: StepStatistics, zero: np.ndarray) -> Ambient:
        use = zero & (readings.count > 0)
        return cls(readings.mid_time_s[use], readings.mean[use])

    def at(self, time_s: np.ndarray) -> np.ndarray:
        """Linear in time between the zero steps; constant beyond the first and last."""
        return np.interp(time_s, self.time_s, self.field_nt)

    def drift_nt(self, first_s: float, last_s: float) -> float:
        """Range of the zero-step fields from the last before ``first_s`` to the first after
        ``last_s``; NaN when one side is missing."""
        before = np.flatnonzero(self.time_s < first_s)
        after = np.flatnonzero(self.time_s > last_s)
        if not (before.size and after.size):
            return math.nan
        return float(np.ptp(self.field_nt[before[-1]:after[0] + 1]))


def _drift_exclusion(drift_nt: float, limit_nt: float | None) -> str | None:
    if limit_nt is not None and drift_nt > limit_nt:
        return (f"ambient changed by {drift_nt:.3g} nT between the zero steps bracketing it "
                f"(limit {limit_nt:.3g} nT)")
    return None


# -- the result a solve stores ------------------------------------------------------------
def _json(value: Any) -> Any:
    """JSON-ready details: numpy to Python, non-finite numbers to None."""
    if isinstance(value, Mapping):
        return {str(k): _json(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return _json(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_json(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, datetime):
        return value.astimezone(UTC).isoformat()
    return value


def _result(run: Run, *, quantity: str, unit: str, value: float, u: float,
            coverage: StatedCoverage, details: dict[str, Any]) -> Result:
    if not (math.isfinite(value) and math.isfinite(u)):
        raise ValueError(f"the solve gave a non-finite {quantity} ({value} ± {u} {unit})")
    return Result(run=run, quantity=quantity, unit=unit, value=float(value),
                  standard_uncertainty=float(u), coverage_factor=coverage.k,
                  expanded_uncertainty=coverage.k * float(u),
                  details=_json({**details, "coverage": coverage.basis}),
                  software_version=__version__)
