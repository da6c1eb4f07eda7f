"""Acquisition of a run's sequence on a station (runs on the station worker).

The plan comes from :mod:`gausslab.runs.plans` (coil constant, orthogonality, magnetometer,
ambient survey); each step sets the currents of the run's axes for ``dwell_s`` while the
magnetometer's readings, the currents measured with them (and, for a magnetometer
calibration, the device under test) are recorded.

How it behaves, and why:

- **Batches.** Readings are buffered and written every :data:`BATCH_WALL_S` of wall time
  (and at every step end), each batch in one transaction with the run's heartbeat: the
  browser sees the record grow, and a fault loses at most one batch.
- **Checkpoints.** ``run.checkpoint`` counts the repetitions completed. A run that is
  paused, or whose worker died, restarts at its checkpoint: the steps of the interrupted
  repetition are kept, marked ``abandoned`` with the reason, and recorded again, so the
  solve sees every planned step exactly once.
- **Interlocks.** A reading below the quality threshold, or an ambient disturbance (the
  readings of a step, after its dead band, spreading more than a threshold), holds the
  run and repeats the step; too many repeats fail the run. A measured current beyond the
  coil's limit, or far from the setpoint, stops the run at once.
- **Safe state.** Every exit from the station block sets 0 A and switches the outputs
  off. If the process dies instead, the station guard (:func:`guard_station`, in the
  worker's main process) sees the station lock released while the run is still marked
  running, makes the coils safe and queues the run again to resume.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable
from datetime import datetime, timedelta
from typing import TypeVar

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from gausslab.db import utcnow
from gausslab.hardware.clock import Clock, sleep_until
from gausslab.hardware.errors import InstrumentError, MalformedResponse
from gausslab.hardware.gsm19 import Reading
from gausslab.hardware.station import Station
from gausslab.runs import rollups
from gausslab.runs.models import Procedure, Run, RunEvent, RunState, RunStep, StepStatus
from gausslab.runs.plans import PlannedStep, current_channel, first_step_of
from gausslab.runs.records import SampleRow, write_samples
from gausslab.runs.schemas import InterlockSettings
from gausslab.runs.service import plan_of, transition
from gausslab.runs.station_lock import StationLock, unsafe_marker

log = logging.getLogger(__name__)
T = TypeVar("T")

#: wall seconds between sample batches (and abort/pause checks)
BATCH_WALL_S = 0.5
#: a run whose worker dies more often than this is failed instead of resumed
MAX_RESUMES = 3
#: wall seconds an acquisition waits for the station lock (another run finishing)
LOCK_WAIT_S = 30.0
#: wall seconds between two checks of the station guard
GUARD_PERIOD_S = 1.0
ALIVE_STATES = (RunState.running, RunState.paused)
#: malformed answers in a row an instrument may give before the run fails: one bad line
#: (noise on a serial line) is skipped and recorded as an event, a broken link is not
MAX_CONSECUTIVE_MALFORMED = 3


class RunAborted(Exception):
    """An operator asked the run to stop."""


class PauseRequested(Exception):
    """An operator asked the run to pause."""


class StepInterrupted(Exception):
    """An interlock tripped: hold, then repeat the step."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class InterlockStop(Exception):
    """An interlock that stops the run (over-current)."""


def _retrying(rec: Recorder, what: str, read: Callable[[], T], step: int) -> T:
    """``read()``, skipping up to MAX_CONSECUTIVE_MALFORMED - 1 malformed answers."""
    for attempt in range(1, MAX_CONSECUTIVE_MALFORMED + 1):
        try:
            return read()
        except MalformedResponse as exc:
            if attempt == MAX_CONSECUTIVE_MALFORMED:
                raise InstrumentError(
                    f"{what}: {attempt} malformed answers in a row; last: {exc}"
                ) from exc
            rec.event("instrument_retry", f"{what}: skipped a malformed answer ({exc})",
                      step=step)
    raise AssertionError("unreachable")


def worker_identity() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


class Recorder:
    """The run's writer: buffered samples, steps, events and the heartbeat, committed
    together so that a crash leaves a consistent record."""

    def __init__(self, session: Session, run: Run, clock: Clock) -> None:
        self.session, self.run, self.clock = session, run, clock
        self._buffer: list[SampleRow] = []
        self._flushed_at = time.monotonic()

    def add(self, time: datetime, channel: str, value: float, step: int) -> None:
        self._buffer.append(SampleRow(time, channel, float(value), step))

    def add_reading(self, reading: Reading, currents_a: dict[str, float], step: int) -> None:
        """One magnetometer reading with the currents sampled with it. The currents get the
        reading's time: a source holds its setpoint within a step, and under an accelerated
        clock "now" drifts far past the reading's instant."""
        self.add(reading.time, "field_nt", reading.field_nt, step)
        self.add(reading.time, "quality", reading.quality, step)
        for axis, current in currents_a.items():
            self.add(reading.time, current_channel(axis, len(currents_a)), current, step)
        if time.monotonic() - self._flushed_at >= BATCH_WALL_S:
            self.flush()

    def event(self, kind: str, message: str, *, step: int | None = None,
              repetition: int | None = None) -> None:
        self.session.add(RunEvent(run_id=self.run.id, time=self.clock.now(), kind=kind,
                                  message=message, step=step, repetition=repetition))
        log.info("run %s: %s: %s", self.run.id, kind, message)

    def write_pending(self) -> None:
        """Add the buffered samples to the session's transaction."""
        if self._buffer:
            write_samples(self.session, self.run.id, self._buffer)  # COPY on PostgreSQL
            self._buffer = []

    def flush(self) -> None:
        """Write what is buffered, beat the heart, commit; then obey abort and pause."""
        self.write_pending()
        self.run.heartbeat_at = utcnow()
        self.session.commit()
        self._flushed_at = time.monotonic()
        self.check_requests()

    def check_requests(self) -> None:
        """Raise :class:`RunAborted` or :class:`PauseRequested` if an operator asked."""
        abort, pause = self.session.execute(
            select(Run.abort_requested_at, Run.pause_requested_at).where(Run.id == self.run.id)
        ).one()
        if abort is not None:
            raise RunAborted("aborted by the operator")
        if pause is not None:
            raise PauseRequested()


def _abandon(session: Session, run: Run, *, from_repetition: int | None = None,
             step: RunStep | None = None, note: str) -> None:
    """Mark steps abandoned (kept, never solved): one step, or all from a repetition on."""
    targets = [step] if step is not None else [
        s for s in run.steps
        if s.repetition >= (from_repetition or 0) and s.status != StepStatus.abandoned
    ]
    for s in targets:
        s.status = StepStatus.abandoned
        s.note = note


def _record_step(rec: Recorder, station: Station, run: Run, index: int, planned: PlannedStep,
                 interlocks: InterlockSettings) -> None:
    """Switch to the step's currents and sample until its dwell time has passed."""
    axes = run.axes
    # Readings still queued were taken before the switch; dropping them first (not after
    # the switch) means a slow switch cannot cost readings of the new step.
    station.magnetometer.flush()
    for axis in axes:
        station.current_sources[axis].current_setpoint_a = planned.current(axis)
    # The step starts once the sources have confirmed the setpoints: under an accelerated
    # clock even the command round trip is seconds of station time.
    started = station.clock.now()
    ends = started + timedelta(seconds=run.parameters["dwell_s"])
    settled = started + timedelta(seconds=run.parameters["dead_band_s"])
    step = RunStep(run_id=run.id, index=index, repetition=planned.repetition,
                   commanded_current_a=planned.current(axes[0]) if len(axes) == 1 else None,
                   currents={axis: planned.current(axis) for axis in axes},
                   started_at=started, ended_at=ends, status=StepStatus.recording)
    run.steps.append(step)  # through the collection, so run.steps stays current
    rec.flush()
    fluxgate = station.fluxgate if run.procedure == Procedure.magnetometer else None
    cycle = timedelta(seconds=station.magnetometer.cycle_s)
    low, high = float("inf"), float("-inf")
    try:
        def next_reading() -> Reading:
            return _retrying(rec, "magnetometer", station.magnetometer.read_reading, index)

        while (reading := next_reading()).time < ends:
            if reading.time < started:
                continue  # taken before the switch
            currents = {
                axis: _retrying(rec, f"current measurement {axis}",
                                lambda axis=axis: station.measure_current_a(axis), index)
                for axis in axes
            }
            rec.add_reading(reading, currents, index)
            if fluxgate is not None:
                _record_fluxgate(rec, fluxgate, index)
            last = reading.time + cycle >= ends  # the next reading would fall after the dwell
            for axis, current in currents.items():
                _check_current(station, axis, current, planned.current(axis), interlocks, index)
            if reading.quality < interlocks.min_quality:
                raise StepInterrupted(
                    "magnetometer_quality",
                    f"magnetometer quality {reading.quality} below {interlocks.min_quality} "
                    f"at {reading.time:%H:%M:%S} UTC",
                )
            if reading.time >= settled:
                low, high = min(low, reading.field_nt), max(high, reading.field_nt)
                if high - low > interlocks.disturbance_nt:
                    raise StepInterrupted(
                        "ambient_disturbance",
                        f"ambient disturbance: the field varied by {high - low:.1f} nT within "
                        f"the step (limit {interlocks.disturbance_nt:g} nT)",
                    )
            if last:
                break  # rather than wait a cycle for a reading that would not be used
    except StepInterrupted as exc:
        step.ended_at = station.clock.now()
        _abandon(rec.session, run, step=step, note=f"interlock: {exc}")
        raise
    # The schedule keeps when the step really ended: the next one starts now.
    step.ended_at = min(ends, station.clock.now())
    step.status = StepStatus.complete
    rec.flush()


def _check_current(station: Station, axis: str, measured: float, commanded: float,
                   interlocks: InterlockSettings, index: int) -> None:
    limit_a = station.current_sources[axis].max_current_a
    tolerance_a = interlocks.current_tolerance * abs(commanded) + 1e-3
    if abs(measured) > limit_a or abs(measured - commanded) > tolerance_a:
        raise InterlockStop(
            f"over-current interlock: axis {axis} measured {measured:.6f} A with "
            f"{commanded:.6f} A commanded (limit {limit_a:g} A) at step {index}"
        )


def _record_fluxgate(rec: Recorder, fluxgate, index: int) -> None:
    """The magnetometer under test, sampled with each scalar reading (its own timestamp)."""
    fluxgate.flush()
    reading = fluxgate.read_reading()
    for component, value in zip("uvw", reading.field_nt):
        rec.add(reading.time, f"dut_{component}_nt", value, index)
    rec.add(reading.time, "dut_overload", float(reading.overloaded), index)


def _carry_out(rec: Recorder, station: Station, run: Run, plan: list[PlannedStep]) -> None:
    """Record the plan from the run's checkpoint to the end, obeying interlocks and pause."""
    interlocks = InterlockSettings.model_validate(run.parameters.get("interlocks", {}))
    _energise(station, run)
    position = first_step_of(plan, run.checkpoint)
    next_index = max((s.index for s in run.steps), default=-1) + 1
    repeats = 0
    while position < len(plan):
        planned = plan[position]
        index, next_index = next_index, next_index + 1
        try:
            _record_step(rec, station, run, index, planned, interlocks)
            repeats = 0
            position += 1
            # A repetition is complete once the next step belongs to the next one.
            if position == len(plan) or plan[position].repetition > planned.repetition:
                run.checkpoint = planned.repetition + 1
            run.progress = position / len(plan)
            rec.flush()
        except StepInterrupted as exc:
            repeats += 1
            if repeats > interlocks.max_repeats:
                raise RuntimeError(
                    f"step {position + 1} of {len(plan)} was interrupted {repeats} times; "
                    f"last: {exc}"
                ) from exc
            rec.event(exc.kind, f"{exc}; holding {interlocks.hold_s:g} s, then repeating "
                      "the step", step=index, repetition=planned.repetition)
            rec.flush()
            _hold(rec, station.clock, interlocks.hold_s)
        except PauseRequested:
            _pause(rec, station, run)
            position = first_step_of(plan, run.checkpoint)
            _energise(station, run)


def _energise(station: Station, run: Run) -> None:
    """Outputs of the run's axes on, at 0 A."""
    for axis in run.axes:
        source = station.current_sources[axis]
        source.current_setpoint_a = 0.0
        source.output_enabled = True


def _hold(rec: Recorder, clock: Clock, hold_s: float) -> None:
    """Wait ``hold_s`` station seconds, still obeying abort (a pause waits its turn)."""
    until = clock.now() + timedelta(seconds=hold_s)
    batch = timedelta(seconds=BATCH_WALL_S * clock.acceleration)  # in station time
    while (now := clock.now()) < until:
        sleep_until(clock, min(until, now + batch))
        try:
            rec.flush()
        except PauseRequested:
            return


def _pause(rec: Recorder, station: Station, run: Run) -> None:
    """Coils safe, wait for resume (or abort); the interrupted repetition starts again."""
    station.safe_state()
    repetition = run.checkpoint  # the first repetition not yet complete
    _abandon(rec.session, run, from_repetition=repetition,
             note="interrupted by a pause; the repetition was recorded again")
    transition(rec.session, run, RunState.paused)
    rec.event("paused", f"paused by the operator in repetition {repetition + 1}; coils "
              "de-energised", repetition=repetition)
    rec.session.commit()
    while True:
        time.sleep(BATCH_WALL_S)
        try:
            rec.flush()  # heartbeat; raises RunAborted on abort
        except PauseRequested:
            continue
        break
    transition(rec.session, run, RunState.running)
    rec.event("resumed", f"resumed by the operator at repetition {run.checkpoint + 1}",
              repetition=run.checkpoint)
    rec.session.commit()


def _claim(session: Session, run_id: int) -> Run | None:
    """The queued run, now running on this worker; None if it is not queued."""
    run = session.get(Run, run_id)
    if run is None or run.state != RunState.queued:
        return None
    resuming = bool(run.steps)
    transition(session, run, RunState.running)
    run.worker = worker_identity()
    run.heartbeat_at = utcnow()
    run.started_at = run.started_at or utcnow()
    if resuming:
        _abandon(session, run, from_repetition=run.checkpoint,
                 note="interrupted when its worker stopped; the repetition was recorded again")
    session.commit()
    return run


def acquire(
    sessions: sessionmaker[Session], run_id: int, open_station: Callable[[], Station]
) -> RunState:
    """Carry out (or resume) the run's sequence; returns the state the run ends in."""
    with sessions() as session:
        run = session.get(Run, run_id)
        if run is None or run.state != RunState.queued:
            return run.state if run else RunState.failed  # done already, or never was
        with StationLock(run.station, timeout=LOCK_WAIT_S) as lock:
            if not lock.held:  # never left queued in silence: the run says why it did not start
                transition(session, run, RunState.failed,
                           error=f"station {run.station} stayed busy for {LOCK_WAIT_S:g} s: "
                                 f"another process holds its lock ({lock.path}); nothing was "
                                 "energised")
                run.finished_at = utcnow()
                session.commit()
                return run.state
            session.expire_all()
            run = _claim(session, run_id)
            if run is None:
                return session.get(Run, run_id).state
            return _acquire_claimed(session, run, open_station)


def _acquire_claimed(session: Session, run: Run, open_station: Callable[[], Station]
                     ) -> RunState:
    plan = plan_of(run)
    clock: Clock | None = None
    rec: Recorder | None = None
    opened: list[Station] = []
    try:
        with open_station() as station:  # leaving it, always: coils in the safe state
            opened.append(station)
            clock = station.clock
            rec = Recorder(session, run, clock)
            if run.resumes:
                rec.event("resumed", f"resumed at repetition {run.checkpoint + 1} after "
                          "its worker stopped", repetition=run.checkpoint)
            elif run.checkpoint == 0 and not run.steps:
                run.started_at = clock.now()
            if missing := [a for a in run.axes if a not in station.current_sources]:
                raise RuntimeError(
                    f"station {station.name!r} has no current source for axis "
                    f"{', '.join(missing)}"
                )
            if run.procedure == Procedure.magnetometer and station.fluxgate is None:
                raise RuntimeError(f"station {station.name!r} has no magnetometer under test "
                                   "(fluxgate) for a magnetometer calibration")
            _carry_out(rec, station, run, plan)
    except RunAborted as exc:
        return _finish(session, run, clock, rec, RunState.aborted, str(exc), opened)
    except Exception as exc:
        log.exception("run %s failed during acquisition", run.id)
        return _finish(session, run, clock, rec, RunState.failed, f"acquisition failed: {exc}",
                       opened)
    return _finish(session, run, clock, rec, RunState.acquired, None, opened)


def _finish(session: Session, run: Run, clock: Clock | None, rec: Recorder | None,
            state: RunState, error: str | None, opened: list[Station]) -> RunState:
    """End the run in ``state``, keeping every sample that reached the buffer, and say so
    if the coils could not be confirmed de-energised (the guard then keeps trying)."""
    try:
        if rec is not None:
            rec.write_pending()
        session.commit()
    except Exception:  # the buffer is lost, what was committed before is kept
        log.exception("run %s: the last batch could not be written", run.id)
        session.rollback()
    for step in run.steps:
        if step.status == StepStatus.recording:
            step.status = StepStatus.abandoned
            step.note = f"the run ended during the step ({state})"
    if opened and opened[0].safe_confirmed is False:
        unsafe_marker(run.station).touch()
        warning = ("the coils could NOT be confirmed de-energised; the station guard keeps "
                   "trying")
        session.add(RunEvent(run_id=run.id, time=clock.now() if clock else utcnow(),
                             kind="safe_state_unconfirmed", message=warning))
        if state == RunState.acquired:  # the record is complete, the station is not safe
            state, error = RunState.failed, warning
        else:
            error = f"{error}; {warning}"
    transition(session, run, state, error=error)
    run.finished_at = clock.now() if clock else utcnow()
    session.commit()
    try:  # the record is complete: its overview once (derived data, rebuilt at will)
        rollups.build(session, run.id)
        session.commit()
    except Exception:
        log.exception("run %s: rollups not built; overviews decimate the raw samples", run.id)
        session.rollback()
    return run.state


def _safe(open_station: Callable[[], Station]) -> tuple[bool, str]:
    """Make the station safe: (confirmed, what happened)."""
    try:
        with open_station() as station:
            pass  # leaving the block is what makes the station safe
    except Exception as exc:  # the message says what is unknown
        log.exception("could not reach the station's instruments")
        return False, f"its instruments could not be reached ({exc})"
    if station.safe_confirmed:
        return True, "its coils were de-energised"
    return False, "its coils could NOT be confirmed de-energised"


def guard_station(
    sessions: sessionmaker[Session], station_name: str, open_station: Callable[[], Station]
) -> list[int]:
    """Check once that the runs this station has running are alive.

    A run marked running or paused whose station lock is free lost its worker: make the
    coils safe, then queue it again to resume from its checkpoint (or fail it after
    :data:`MAX_RESUMES`). A station whose coils an ended run could not confirm safe gets
    the safe state again, until it is confirmed. Returns the ids of the runs to dispatch.
    """
    with StationLock(station_name) as lock:
        if not lock.held:
            return []  # an acquisition is alive and holds the station
        marker = unsafe_marker(station_name)
        with sessions() as session:
            orphans = session.scalars(
                select(Run).where(Run.station == station_name, Run.state.in_(ALIVE_STATES))
            ).all()
            if not orphans and not marker.exists():
                return []
            confirmed, safe = _safe(open_station)
            if confirmed:
                marker.unlink(missing_ok=True)
            else:
                marker.touch()
            requeued = []
            for run in orphans:
                message = f"the station worker stopped during acquisition; {safe}"
                session.add(RunEvent(run_id=run.id, time=utcnow(), kind="worker_lost",
                                     message=message, repetition=run.checkpoint))
                if run.abort_requested_at is not None:
                    transition(session, run, RunState.aborted,
                               error=f"aborted by the operator; {message}")
                    run.finished_at = utcnow()
                    continue
                if run.resumes >= MAX_RESUMES:
                    transition(session, run, RunState.failed,
                               error=f"{message}; not resumed, it had been resumed "
                                     f"{run.resumes} times already; the data recorded until "
                                     "then is kept")
                    run.finished_at = utcnow()
                    continue
                transition(session, run, RunState.queued)
                run.resumes += 1
                run.pause_requested_at = None
                requeued.append(run.id)
            session.commit()
            return requeued


def guard_forever(
    sessions: sessionmaker[Session], station_name: str, open_station: Callable[[], Station],
    dispatch: Callable[[int], None], stop: Callable[[], bool] = lambda: False,
) -> None:
    """The station guard loop (a daemon thread of the station worker's main process)."""
    while not stop():
        try:
            for run_id in guard_station(sessions, station_name, open_station):
                dispatch(run_id)
        except Exception:  # the guard must outlive a database hiccup
            log.exception("station guard %s: check failed", station_name)
        time.sleep(GUARD_PERIOD_S)
