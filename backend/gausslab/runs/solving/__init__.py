"""Solving a recorded run: segmentation → per-repetition estimates → result.

One solver per procedure, chosen by :func:`solve`:

- coil constant (SCIENCE §1): closed form per repetition;
- orthogonality (§2): the corrected double-coil model per repetition, Levenberg–Marquardt;
- magnetometer (§4): thesis eq. 33 in the calibrated coil system, no field nulling;
- ambient survey (§5): peak-to-peak in windows → u(B), hour-of-day profile.

All of them read the record through :class:`StepRecord`: only the complete steps (an
interrupted step is kept as ``abandoned`` and repeated, never solved), in plan order, and of
each step only the samples after its dead band. The ambient field at an excitation step is
interpolated in time between the zero steps around it.

The coil constant's, the orthogonality's and the magnetometer calibration's uncertainties
are GUM budgets from the run's newest budget version (gausslab.budgets: the type A
repeatability of the repetitions and the type B rows) of the model at the mean readings: the
coil constant's measurement chain and the double-coil model (sensitivities by the implicit-
function theorem) each validated by a Monte Carlo that evaluates the full model, every trial
solved; eq. 33 of the magnetometer by central differences through its solve, one budget per
reported quantity, no Monte Carlo. The ambient survey's uncertainty is type A (the variation
between its windows); its budget is stored but not used here.

The package: :mod:`.record` (the record through :class:`StepRecord` and the ambient from the
zero steps; the stored result), :mod:`.parameters` (the coil constants and angles a solve
uses), :mod:`.uncertainty` (type A, model inputs from the budget's rows, the budget tables and
the Monte Carlo validation the budgets share), one module per procedure with its solver and
its budget (:mod:`.coil_constant`, :mod:`.orthogonality`, :mod:`.magnetometer`,
:mod:`.ambient_survey`), and here :data:`SOLVERS` and :func:`solve`.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from sqlalchemy.orm import Session, sessionmaker

from gausslab.db import utcnow
from gausslab.runs.models import Procedure, Result, Run, RunState
from gausslab.runs.service import transition
from gausslab.runs.solving.ambient_survey import solve_ambient_survey
from gausslab.runs.solving.coil_constant import coil_constant_budget_model, solve_coil_constant
from gausslab.runs.solving.magnetometer import solve_magnetometer
from gausslab.runs.solving.orthogonality import (
    ORTHOGONALITY_MONTE_CARLO_TRIALS,
    solve_orthogonality,
)
from gausslab.runs.solving.parameters import coil_parameters

#: the dispatch, and what other code imports from gausslab.runs.solving
__all__ = [
    "ORTHOGONALITY_MONTE_CARLO_TRIALS",
    "SOLVERS",
    "coil_constant_budget_model",
    "coil_parameters",
    "solve",
    "solve_coil_constant",
]

log = logging.getLogger(__name__)


# -- the solve task ----------------------------------------------------------------------
SOLVERS: dict[str, Callable[[Session, Run], Result]] = {
    Procedure.coil_constant: solve_coil_constant,
    Procedure.orthogonality: solve_orthogonality,
    Procedure.magnetometer: solve_magnetometer,
    Procedure.ambient_survey: solve_ambient_survey,
}


def solve(sessions: sessionmaker[Session], run_id: int) -> RunState:
    """Solve an acquired run and store its result; returns the state the run ends in."""
    with sessions() as session:
        run = session.get(Run, run_id)
        if run is None or run.state != RunState.acquired:
            return run.state if run else RunState.failed  # solved already, or not ready
        transition(session, run, RunState.solving)
        session.commit()
        try:
            solver = SOLVERS.get(run.procedure)
            if solver is None:
                raise ValueError(f"no solver for the procedure {run.procedure!r}")
            session.add(solver(session, run))
            transition(session, run, RunState.solved)
        except Exception as exc:  # the record stays; the error says why
            log.exception("run %s failed to solve", run_id)
            session.rollback()
            transition(session, run, RunState.failed, error=f"solve failed: {exc}")
        run.finished_at = run.finished_at or utcnow()
        session.commit()
        return run.state
