"""Solving a recorded coil-constant run: segmentation → per-repetition S → result."""

import logging
from datetime import datetime

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from gausslab import __version__
from gausslab.db import utcnow
from gausslab.runs.models import Result, Run, RunState, Sample, StepStatus
from gausslab.runs.service import transition
from gausslab.science.coil_constant import solve_coil_constant_sequence
from gausslab.science.gum import certificate_coverage_factor
from gausslab.science.timerecords import segment_by_schedule, step_statistics

log = logging.getLogger(__name__)


def _channel(session: Session, run_id: int, channel: str, t0: datetime, steps: list[int]):
    rows = session.execute(
        select(Sample.time, Sample.value)
        .where(Sample.run_id == run_id, Sample.channel == channel, Sample.step.in_(steps))
        .order_by(Sample.time)
    ).all()
    time_s = np.array([(t - t0).total_seconds() for t, _ in rows])
    return time_s, np.array([v for _, v in rows])


def solve_coil_constant(session: Session, run: Run) -> Result:
    # Steps interrupted and recorded again (pause, interlock, lost worker) are kept in the
    # record but never solved: each planned step counts once.
    steps = [s for s in run.steps if s.status == StepStatus.complete]
    abandoned = [s for s in run.steps if s.status == StepStatus.abandoned]
    if not steps:
        raise ValueError("the run recorded no complete steps")
    t0 = steps[0].started_at
    start_s = np.array([(s.started_at - t0).total_seconds() for s in steps])
    end_s = np.array([(s.ended_at - t0).total_seconds() for s in steps])
    dead_band_s = run.parameters["dead_band_s"]

    def step_means(channel: str):
        time_s, values = _channel(session, run.id, channel, t0, [s.index for s in steps])
        index = segment_by_schedule(time_s=time_s, step_start_s=start_s, step_end_s=end_s,
                                    dead_band_s=dead_band_s)
        return step_statistics(time_s=time_s, values=values, step_index=index,
                               n_steps=len(steps))

    field, current = step_means("field_nt"), step_means("current_a")
    # A step without readings after its dead band cannot contribute; the solver then
    # excludes the repetition it belonged to, and says so.
    measured = (field.count > 0) & (current.count > 0)
    solved = solve_coil_constant_sequence(
        step_repetition=np.array([s.repetition for s in steps])[measured],
        step_current_a=current.mean[measured],
        step_field_nt=field.mean[measured],
        step_time_s=field.mid_time_s[measured],
        drift_limit_nt=run.parameters.get("drift_limit_nt"),
    )
    # Repetitions that drift in time are not independent: u = s/sqrt(n_eff).
    u = solved.std_error_effective_nt_per_a
    coverage = certificate_coverage_factor(degrees_of_freedom=solved.degrees_of_freedom)
    return Result(
        run=run,
        quantity="coil constant",
        unit="nT/A",
        value=solved.constant_nt_per_a,
        standard_uncertainty=u,
        coverage_factor=coverage.k,
        expanded_uncertainty=coverage.k * u,
        details={
            "method": "closed form per repetition (thesis eq. 20); type A only: s/sqrt(n_eff)",
            "coverage": coverage.basis,
            "n": solved.n,
            "n_effective": solved.n_effective,
            "lag1_autocorrelation": solved.lag1_autocorrelation,
            "degrees_of_freedom": solved.degrees_of_freedom,
            "std_dev_nt_per_a": solved.std_dev_nt_per_a,
            "std_error_nt_per_a": solved.std_error_nt_per_a,
            "std_error_effective_nt_per_a": u,
            "per_repetition_nt_per_a": [
                None if not np.isfinite(v) else float(v) for v in solved.per_repetition_nt_per_a
            ],
            "repetition_time_s": [float(t) for t in solved.repetition_time_s],
            "excluded": [[int(r), str(why)] for r, why in solved.excluded],
            "samples_per_step": field.count.tolist(),
            "steps_without_readings": np.flatnonzero(~measured).tolist(),
            "abandoned_steps": [[s.index, s.note or ""] for s in abandoned],
        },
        software_version=__version__,
    )


def solve(sessions: sessionmaker[Session], run_id: int) -> RunState:
    """Solve an acquired run and store its result; returns the state the run ends in."""
    with sessions() as session:
        run = session.get(Run, run_id)
        if run is None or run.state != RunState.acquired:
            return run.state if run else RunState.failed  # solved already, or not ready
        transition(session, run, RunState.solving)
        session.commit()
        try:
            session.add(solve_coil_constant(session, run))
            transition(session, run, RunState.solved)
        except Exception as exc:  # the record stays; the error says why
            log.exception("run %s failed to solve", run_id)
            session.rollback()
            transition(session, run, RunState.failed, error=f"solve failed: {exc}")
        run.finished_at = run.finished_at or utcnow()
        session.commit()
        return run.state
