"""Acquisition of a coil-constant sequence on a station (runs on the station worker).

The sequence is thesis Table 8: zero, +I, −I, each for ``dwell_s``, repeated, with a
closing zero step so that every excitation has ambient readings before and after it.
Every reading and every step's schedule is committed as it happens, so a failure keeps
everything measured so far. Whatever happens, the station
leaves in its safe state (0 A, outputs off).
"""

import logging
from collections.abc import Callable
from dataclasses import dataclass
from datetime import timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from gausslab.db import utcnow
from gausslab.hardware.clock import sleep_until
from gausslab.hardware.station import Station
from gausslab.runs.models import Run, RunState, RunStep, Sample
from gausslab.runs.service import transition

log = logging.getLogger(__name__)


class RunAborted(Exception):
    """An operator asked the run to stop."""


def _check_abort(session: Session, run: Run) -> None:
    if session.scalar(select(Run.abort_requested_at).where(Run.id == run.id)) is not None:
        raise RunAborted("aborted by the operator")


@dataclass(frozen=True)
class PlannedStep:
    repetition: int
    current_a: float


def plan_coil_constant(*, current_a: float, repetitions: int) -> list[PlannedStep]:
    """Zero, +I, −I per repetition, then a closing zero (labelled with the last repetition)."""
    steps = [
        PlannedStep(rep, sign * current_a)
        for rep in range(repetitions)
        for sign in (0.0, 1.0, -1.0)
    ]
    return [*steps, PlannedStep(repetitions - 1, 0.0)]


def _record_step(
    session: Session, station: Station, run: Run, index: int, step: PlannedStep
) -> None:
    """Switch to the step's current and sample until its dwell time has passed.

    Each reading is committed as it arrives: the browser sees it live, and a fault
    loses nothing already measured.
    """
    source = station.current_sources[run.axis.name]
    source.current_setpoint_a = step.current_a
    # The step starts once the source has confirmed the setpoint: under an accelerated
    # clock even the command round trip is seconds of station time.
    started = station.clock.now()
    ends = started + timedelta(seconds=run.parameters["dwell_s"])
    session.add(RunStep(run_id=run.id, index=index, repetition=step.repetition,
                        commanded_current_a=step.current_a, started_at=started, ended_at=ends))
    session.commit()
    station.magnetometer.flush()
    while (reading := station.magnetometer.read_reading()).time < ends:
        current = source.current_a
        session.add_all([
            Sample(run_id=run.id, time=reading.time, channel="field_nt",
                   value=reading.field_nt, step=index),
            Sample(run_id=run.id, time=reading.time, channel="quality",
                   value=reading.quality, step=index),
            # Sampled with the reading: the source holds its setpoint within the step, and
            # under an accelerated clock "now" would drift far past the reading's instant.
            Sample(run_id=run.id, time=reading.time, channel="current_a",
                   value=current, step=index),
        ])
        session.commit()
        _check_abort(session, run)
    sleep_until(station.clock, ends)


def acquire(
    sessions: sessionmaker[Session], run_id: int, open_station: Callable[[], Station]
) -> RunState:
    """Carry out the run's sequence on the station; returns the state the run ends in."""
    with sessions() as session:
        run = session.get(Run, run_id)
        if run is None or run.state != RunState.queued:
            return run.state if run else RunState.failed  # done already, or never was
        transition(session, run, RunState.running)
        run.started_at = utcnow()
        session.commit()
        plan = plan_coil_constant(
            current_a=run.parameters["current_a"], repetitions=run.parameters["repetitions"]
        )
        clock = None
        try:
            with open_station() as station:  # leaving it, always: coils in the safe state
                clock = station.clock
                run.started_at = clock.now()
                if run.axis.name not in station.current_sources:
                    raise RuntimeError(
                        f"station {station.name!r} has no current source for axis {run.axis.name}"
                    )
                source = station.current_sources[run.axis.name]
                source.current_setpoint_a = 0.0
                source.output_enabled = True
                for index, step in enumerate(plan):
                    _record_step(session, station, run, index, step)
                    run.progress = (index + 1) / len(plan)
                    session.commit()
        except RunAborted as exc:
            session.rollback()
            transition(session, run, RunState.aborted, error=str(exc))
            run.finished_at = clock.now()
            session.commit()
            return run.state
        except Exception as exc:
            log.exception("run %s failed during acquisition", run_id)
            session.rollback()
            transition(session, run, RunState.failed, error=f"acquisition failed: {exc}")
            run.finished_at = clock.now() if clock else utcnow()
            session.commit()
            return run.state
        transition(session, run, RunState.acquired)
        run.finished_at = clock.now()
        session.commit()
        return run.state


def recover_station(
    sessions: sessionmaker[Session], station_name: str, open_station: Callable[[], Station]
) -> list[int]:
    """When a station worker starts: put the instruments in the safe state, and fail the
    runs a stopped worker left running on this station (their data is kept).

    Returns the ids of the runs it failed.
    """
    try:
        with open_station():
            pass  # leaving the block is what makes the station safe
        safe = "the coils were de-energised when it restarted"
    except Exception as exc:  # the runs are still failed; the message says what is unknown
        log.exception("station %s: could not reach the instruments at start", station_name)
        safe = f"the instruments could not be reached when it restarted ({exc})"
    with sessions() as session:
        orphans = session.scalars(
            select(Run).where(Run.station == station_name, Run.state == RunState.running)
        ).all()
        for run in orphans:
            transition(session, run, RunState.failed,
                       error=f"the station worker stopped during acquisition; {safe}; "
                             "the data recorded until then is kept")
            run.finished_at = utcnow()
        session.commit()
        return [run.id for run in orphans]
