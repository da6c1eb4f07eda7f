"""What the procedures' uncertainty budgets share (SCIENCE §6, §7).

The type A statistics of per-repetition values (:class:`TypeA`: s/sqrt(n_eff), or one
repetition's own u), model inputs made from a run budget's rows (:class:`_RowInputs`) and
the type A repeatability input, the tables of a GUM budget as a result stores them
(``Result.details["budget"]``), and the Monte Carlo validation of a GUM budget: its
trials, seed and displayed histogram, and the JCGM 101 §8 check of the GUM interval.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gausslab.budgets import service as budgets
from gausslab.science import montecarlo
from gausslab.science.coil_constant import effective_sample_size
from gausslab.science.gum import Budget
from gausslab.science.measurement import Input, MeasurementModel


# -- type A over repetitions --------------------------------------------------------------
@dataclass(frozen=True)
class TypeA:
    """Mean of per-repetition values and its type A standard uncertainty."""

    mean: float
    n: int
    std_dev: float
    std_error: float
    n_effective: float
    lag1_autocorrelation: float
    standard_uncertainty: float
    degrees_of_freedom: float

    @classmethod
    def of(cls, values: np.ndarray, *, single_u: float, single_dof: float) -> TypeA:
        """s/sqrt(n_eff) (repetitions autocorrelated in time count as fewer, SCIENCE §6);
        one repetition: ``single_u`` with ``single_dof`` (from its fit)."""
        n = len(values)
        if n == 1:
            return cls(float(values[0]), 1, math.nan, math.nan, 1.0, math.nan, single_u,
                       single_dof)
        s = float(np.std(values, ddof=1))
        n_eff, r1 = effective_sample_size(values=values)
        return cls(float(np.mean(values)), n, s, s / math.sqrt(n), n_eff, r1,
                   s / math.sqrt(n_eff), max(n_eff - 1.0, 1.0))

    def details(self) -> dict[str, Any]:
        return {"value": self.mean, "n": self.n, "std_dev": self.std_dev,
                "std_error": self.std_error, "n_effective": self.n_effective,
                "standard_uncertainty": self.standard_uncertainty,
                "degrees_of_freedom": self.degrees_of_freedom}


def _type_a_note(a: TypeA) -> list[str]:
    if a.n > 1 and a.n_effective < a.n:
        return [(f"repetitions are autocorrelated in time (lag-1 r = "
                 f"{a.lag1_autocorrelation:.2f}): type A uses n_eff = {a.n_effective:.1f} "
                 f"instead of n = {a.n}")]
    return []


# -- GUM budgets from a run budget's rows -------------------------------------------------
def _row_input(row: Mapping[str, Any], name: str, estimate: float, *, reading: float, unit: str,
               description: str) -> Input:
    """A model input with the distribution and scale its budget row states at ``reading``."""
    return Input(name, float(estimate), row["distribution"],
                 budgets.scale(row, reading=reading), unit=unit, description=description,
                 coverage_factor=row.get("coverage_factor")
                 if row.get("expanded_uncertainty") is not None else None)


def _repeatability_input(name: str, u: float, dof: float, unit: str,
                         description: str) -> Input:
    """The type A input (t-distributed with its degrees of freedom; normal if infinite)."""
    if math.isfinite(dof):
        return Input.type_a(name, 0.0, standard_error=u, degrees_of_freedom=dof, unit=unit,
                            description=description)
    return Input.normal(name, 0.0, standard_uncertainty=u, unit=unit, description=description)


class _RowInputs:
    """Model inputs made from a run budget's rows, each remembering the row it came from."""

    def __init__(self, rows: Sequence[Mapping[str, Any]], *, needed: Sequence[str]) -> None:
        self.by_key = {row["key"]: row for row in rows}
        if missing := [key for key in needed if key not in self.by_key]:
            raise ValueError(f"the budget has no {', '.join(missing)} row")
        self.inputs: list[Input] = []
        self.row_of: dict[str, str] = {}

    def add(self, key: str, name: str, estimate: float, *, reading: float, unit: str,
            description: str) -> None:
        self.inputs.append(_row_input(self.by_key[key], name, estimate, reading=reading,
                                      unit=unit, description=description))
        self.row_of[name] = key


def _budget_tables(gum: Budget, model: MeasurementModel, row_of: Mapping[str, str | None],
                   budget_rows: Sequence[Mapping[str, Any]]) -> tuple[list[dict], list[dict]]:
    """The budget's rows (each with the inputs it feeds) and the model's inputs, as stored in
    ``Result.details["budget"]``."""
    inputs = [{
        "name": r.quantity, "key": row_of[r.quantity], "description": r.description,
        "unit": r.unit, "estimate": r.estimate, "distribution": r.distribution,
        "scale": inp.scale, "standard_uncertainty": r.standard_uncertainty,
        "degrees_of_freedom": r.degrees_of_freedom, "uncertainty_type": r.uncertainty_type,
        "sensitivity": r.sensitivity, "contribution": r.contribution, "share": r.share,
    } for r, inp in zip(gum.rows, model.inputs)]
    rows = []
    for row in budget_rows:
        mine = [i for i in inputs if i["key"] == row["key"]]
        single = mine[0] if len(mine) == 1 else None
        rows.append({
            "key": row["key"], "quantity": row["quantity"], "symbol": row["symbol"],
            "unit": row["unit"], "distribution": row["distribution"],
            "source": row["source"], "note": row["note"],
            "inputs": [i["name"] for i in mine],
            "standard_uncertainty": single["standard_uncertainty"] if single else None,
            "sensitivity": single["sensitivity"] if single else None,
            # the inputs of one row are independent: contributions add in quadrature
            "contribution": math.sqrt(sum(i["contribution"] ** 2 for i in mine)),
            "share": sum(i["share"] for i in mine),
        })
    return rows, inputs


# -- Monte Carlo validation of a GUM budget (SCIENCE §7) ----------------------------------
#: Monte Carlo of a coil-constant result: M, the seed (recorded) and the histogram's bins
MONTE_CARLO_TRIALS = 200_000
MONTE_CARLO_SEED = 20_261_214
MONTE_CARLO_BINS = 60
#: n_dig of the GUM validation of a fixed-M run, as the calculators (calculate/service.py):
#: one digit keeps the tolerance above the Monte Carlo noise of 2·10⁵ trials
VALIDATION_DIGITS = 1
#: the share of the trials a displayed histogram spans (the far tails would squeeze it)
DISPLAYED_SHARE = 0.999


def _display_histogram(sample: np.ndarray) -> dict[str, Any]:
    """MONTE_CARLO_BINS bins over the central DISPLAYED_SHARE of the successful trials
    (widened by 5 %), and how many trials lie outside them."""
    y = np.sort(sample[np.isfinite(sample)])
    tail = (1 - DISPLAYED_SHARE) / 2
    lo, hi = float(y[int(tail * (y.size - 1))]), float(y[int((1 - tail) * (y.size - 1))])
    pad = 0.05 * (hi - lo) if hi > lo else max(abs(lo), 1.0) * 1e-9
    edges = np.linspace(lo - pad, hi + pad, MONTE_CARLO_BINS + 1)
    counts = np.histogram(y, bins=edges)[0]
    return {"edges": edges, "counts": counts, "outside": int(y.size - counts.sum()),
            "spans": f"the central {DISPLAYED_SHARE:.1%} of the trials"}


def _budget_monte_carlo(model: MeasurementModel, gum: Budget, *,
                               trials: int = MONTE_CARLO_TRIALS) -> tuple[dict, bool]:
    """M trials of the model in blocks (montecarlo.run's streams and seed), summarised with a
    60-bin histogram, and the GUM interval validated against them (JCGM 101 §8)."""
    started = time.perf_counter()
    sample = np.empty(trials)
    block_size = montecarlo.DEFAULT_BLOCK_SIZE
    for block, start in enumerate(range(0, trials, block_size)):
        size = min(block_size, trials - start)
        sample[start:start + size] = montecarlo.evaluate_block(
            model=model, seed=MONTE_CARLO_SEED, block=block, size=size)
    mc = montecarlo.summarize_sample(model=model, sample=sample, seed=MONTE_CARLO_SEED,
                                     block_size=block_size, display_bins=MONTE_CARLO_BINS)
    check = montecarlo.validate_gum(
        estimate=gum.estimate, standard_uncertainty=gum.combined_standard_uncertainty,
        expanded_uncertainty=gum.expanded_uncertainty(p=0.95), mc=mc, n_dig=VALIDATION_DIGITS)
    return {
        "trials": mc.trials, "failed_trials": mc.failed, "seed": mc.seed,
        "block_size": mc.block_size, "mean": mc.mean,
        "standard_uncertainty": mc.standard_uncertainty,
        "coverage_probability": mc.coverage_probability,
        "interval_95": list(mc.interval), "shortest_interval_95": list(mc.shortest_interval),
        "histogram": _display_histogram(sample),
        "gum_interval_95": list(check.gum_interval),
        "validation": {"d_low": check.d_low, "d_high": check.d_high,
                       "tolerance": check.tolerance, "n_dig": VALIDATION_DIGITS,
                       "validated": check.validated},
        "gum_validated": check.validated,
        "software_version": mc.software_version,
        "elapsed_s": time.perf_counter() - started,
    }, check.validated
