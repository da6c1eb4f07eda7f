"""Propagation of distributions by Monte Carlo (JCGM 101, GUM Supplement 1).

Every input of a :class:`~gausslab.science.measurement.MeasurementModel` is drawn
from its declared PDF and the full model (including any iterative solve) is
evaluated for every trial.  Results carry the seed, the number of trials M, the
numerical tolerance and the software version, and count the trials whose model
evaluation failed (NaN, e.g. a non-converged solve) instead of dropping them
silently.

Reproducibility and chunking: trials are generated in blocks of ``block_size``;
input ``j`` of block ``i`` draws from ``SeedSequence(seed, spawn_key=(i, j))``, an
independent stream.  A run can therefore be split into chunks of whole blocks, evaluated on
different workers (:func:`run_chunk`) and merged (:func:`merge_chunks`) into the
same result as one run, except that the merged quantiles come from a fine common
histogram rather than from the sorted sample.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

import gausslab
from gausslab.science.measurement import MeasurementModel

DEFAULT_BLOCK_SIZE = 100_000
HISTOGRAM_BINS = 2**17


def software_version() -> str:
    return f"gausslab {gausslab.__version__}; numpy {np.__version__}"


def numerical_tolerance(*, standard_uncertainty: float, n_dig: int = 2) -> float:
    """JCGM 101 §7.9.2: delta = half a unit in the last of ``n_dig`` significant digits of u.

    u = c * 10^l with c an n_dig-digit integer; delta = 10^l / 2.
    """
    if not standard_uncertainty > 0 or not math.isfinite(standard_uncertainty):
        raise ValueError(f"standard uncertainty must be finite and > 0, got {standard_uncertainty}")
    if n_dig < 1:
        raise ValueError(f"n_dig must be >= 1, got {n_dig}")
    exponent = math.floor(math.log10(standard_uncertainty)) - n_dig + 1
    # rounding u to n_dig digits can carry into a new decade (9.96 -> 10)
    if round(standard_uncertainty / 10.0**exponent) >= 10**n_dig:
        exponent += 1
    return 0.5 * 10.0**exponent


def input_generator(*, seed: int, block: int, stream: int) -> np.random.Generator:
    """Independent random stream number ``stream`` of block ``block`` of a run with ``seed``.

    Each input has its own stream (its index in the model), so the sample does not
    depend on how the inputs are drawn (in turn or concurrently).
    """
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(block, stream))))


_POOL: ThreadPoolExecutor | None = None
_POOL_MIN_SIZE = 20_000  # below this, thread hand-off costs more than it saves


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=os.cpu_count() or 1, thread_name_prefix="mc-sample")
    return _POOL


def _forget_pool_in_child() -> None:
    # threads do not survive fork (e.g. Celery prefork): a child builds its own pool
    global _POOL
    _POOL = None


os.register_at_fork(after_in_child=_forget_pool_in_child)


def sample_inputs(*, model: MeasurementModel, seed: int, block: int,
                  size: int) -> dict[str, np.ndarray]:
    """Draw ``size`` joint samples of the model's inputs for block ``block``.

    Independent inputs are drawn from their own distributions (numpy releases the GIL
    while filling, so large blocks are drawn on all cores).  Correlated inputs
    (``model.correlation``) must be normal; they are drawn from the multivariate
    normal (JCGM 101 §6.4.8) with one stream for the group.

    Returns
    -------
    dict
        Input name -> ndarray of shape (size,).
    """
    n = len(model.inputs)
    correlated = np.zeros(n, dtype=bool)
    if model.correlation is not None:
        correlated = (np.abs(model.correlation - np.eye(n)) > 0).any(axis=1)
        bad = [x.name for x, c in zip(model.inputs, correlated) if c and x.distribution != "normal"]
        if bad:
            raise ValueError(f"correlated inputs must be normal for Monte Carlo, not {bad}; "
                             "model the shared error source as an input instead")

    def draw(i: int) -> np.ndarray:
        inp = model.inputs[i]
        return inp.sample(rng=input_generator(seed=seed, block=block, stream=i), size=size)

    independent = [i for i in range(n) if not correlated[i]]
    drawn = _pool().map(draw, independent) if size >= _POOL_MIN_SIZE else map(draw, independent)
    values = {model.inputs[i].name: x for i, x in zip(independent, drawn)}
    if correlated.any():
        idx = np.flatnonzero(correlated)
        r = model.correlation[np.ix_(idx, idx)]
        # eigen-factor rather than Cholesky: tolerates a semi-definite matrix (|r| = 1)
        w, v = np.linalg.eigh(r)
        factor = v * np.sqrt(np.clip(w, 0.0, None))
        rng = input_generator(seed=seed, block=block, stream=n)
        z = rng.standard_normal((size, idx.size)) @ factor.T
        for column, i in enumerate(idx):
            inp = model.inputs[i]
            values[inp.name] = inp.estimate + inp.standard_uncertainty * z[:, column]
    return {x.name: values[x.name] for x in model.inputs}


def evaluate_block(*, model: MeasurementModel, seed: int, block: int, size: int) -> np.ndarray:
    """Model values of one block of trials, shape (size,); NaN marks a failed trial."""
    values = sample_inputs(model=model, seed=seed, block=block, size=size)
    y = np.asarray(model.function(values), dtype=float)
    if y.shape != (size,):
        raise ValueError(f"model function returned shape {y.shape}, expected ({size},)")
    return y


@dataclass(frozen=True)
class MonteCarloResult:
    """Summary of the output distribution (JCGM 101 §7).

    Attributes
    ----------
    output, output_unit : str
    trials : int
        M, trials evaluated (including failed ones).
    failed : int
        Trials whose model value was not finite (e.g. the solve did not converge).
        Statistics use the ``trials - failed`` others; a non-zero count must be shown.
    mean, standard_uncertainty : float
        Estimate y and u(y) of the successful trials.
    coverage_probability : float
    interval : tuple of float
        Probabilistically symmetric coverage interval (y_low, y_high).
    shortest_interval : tuple of float
        Shortest coverage interval.
    seed : int
    block_size : int
    numerical_tolerance : float
        delta for ``n_dig`` significant digits of u(y).
    n_dig : int
    adaptive_converged : bool or None
        For :func:`run_adaptive`: whether the stabilisation criterion was met before
        ``max_trials``; None for fixed-M runs.
    exact_quantiles : bool
        True when the intervals come from the sorted sample, False when from the merged
        histogram (resolution ``histogram_edges[1] - histogram_edges[0]``).
    histogram_counts : ndarray, shape (bins,)
    histogram_edges : ndarray, shape (bins + 1,)
    software_version : str
    """

    output: str
    output_unit: str
    trials: int
    failed: int
    mean: float
    standard_uncertainty: float
    coverage_probability: float
    interval: tuple[float, float]
    shortest_interval: tuple[float, float]
    seed: int
    block_size: int
    numerical_tolerance: float
    n_dig: int
    adaptive_converged: bool | None
    exact_quantiles: bool
    histogram_counts: np.ndarray
    histogram_edges: np.ndarray
    software_version: str


def _symmetric_ranks(m: int, p: float) -> tuple[int, int]:
    """0-based ranks of the probabilistically symmetric interval (JCGM 101 §7.7.2)."""
    q = int(p * m + 0.5)
    r = (m - q) // 2 if (m - q) % 2 == 0 else (m - q + 1) // 2
    r = max(r, 1)
    return r - 1, min(r + q, m) - 1


def coverage_intervals(*, sorted_sample: np.ndarray, p: float = 0.95
                       ) -> tuple[tuple[float, float], tuple[float, float]]:
    """Probabilistically symmetric and shortest coverage intervals of a sorted sample.

    The shortest interval minimises y[(r + q)] - y[(r)] over r (JCGM 101 §7.7.3),
    vectorised over all r.

    Parameters
    ----------
    sorted_sample : ndarray, shape (M,)
        Finite values in ascending order.
    p : float
        Coverage probability.
    """
    y = sorted_sample
    m = y.size
    if m < 2:
        raise ValueError("need at least 2 successful trials for a coverage interval")
    lo, hi = _symmetric_ranks(m, p)
    q = min(int(p * m + 0.5), m - 1)
    widths = y[q:] - y[: m - q]
    r = int(np.argmin(widths))
    return (float(y[lo]), float(y[hi])), (float(y[r]), float(y[r + q]))


def _histogram(sample: np.ndarray, edges: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    if edges is None:
        edges = np.linspace(sample[0], sample[-1], 101) if sample[-1] > sample[0] else \
            np.array([sample[0] - 0.5, sample[0] + 0.5])
    counts, _ = np.histogram(sample, bins=edges)
    return counts, edges


def summarize_sample(*, model: MeasurementModel, sample: np.ndarray, seed: int, block_size: int,
                     p: float = 0.95, n_dig: int = 2, adaptive_converged: bool | None = None,
                     display_bins: int = 100) -> MonteCarloResult:
    """Result from the full sample of model values (NaN = failed trial), exact quantiles."""
    finite = np.isfinite(sample)
    y = np.sort(sample[finite])
    if y.size < 2:
        raise ValueError(f"only {y.size} of {sample.size} Monte Carlo trials succeeded")
    mean, u = float(y.mean()), float(y.std(ddof=1))
    interval, shortest = coverage_intervals(sorted_sample=y, p=p)
    counts, edges = _histogram(y, np.linspace(y[0], y[-1], display_bins + 1) if y[-1] > y[0] else None)
    return MonteCarloResult(
        output=model.output, output_unit=model.output_unit, trials=int(sample.size),
        failed=int(sample.size - y.size), mean=mean, standard_uncertainty=u,
        coverage_probability=p, interval=interval, shortest_interval=shortest, seed=seed,
        block_size=block_size,
        numerical_tolerance=numerical_tolerance(standard_uncertainty=u, n_dig=n_dig) if u > 0
        else 0.0, n_dig=n_dig, adaptive_converged=adaptive_converged, exact_quantiles=True,
        histogram_counts=counts, histogram_edges=edges, software_version=software_version())


def _new_seed(seed: int | None) -> int:
    if seed is None:
        return int(np.random.SeedSequence().entropy)  # recorded in the result
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    return int(seed)


def run(*, model: MeasurementModel, trials: int = 1_000_000, seed: int | None = None,
        p: float = 0.95, n_dig: int = 2, block_size: int = DEFAULT_BLOCK_SIZE) -> MonteCarloResult:
    """Fixed-M Monte Carlo run.

    Parameters
    ----------
    model : MeasurementModel
    trials : int
        M (JCGM 101 suggests 10^6 for a 95 % interval).
    seed : int, optional
        Recorded in the result; a fresh one is drawn when omitted.
    p : float
        Coverage probability.
    n_dig : int
        Significant digits of u(y) for the reported numerical tolerance.
    block_size : int
        Trials per independent random stream (memory ~ inputs * block_size * 8 B).

    Returns
    -------
    MonteCarloResult
    """
    if trials < 2:
        raise ValueError(f"trials must be >= 2, got {trials}")
    if block_size < 1:
        raise ValueError(f"block_size must be >= 1, got {block_size}")
    seed = _new_seed(seed)
    sample = np.empty(trials)
    for block, start in enumerate(range(0, trials, block_size)):
        size = min(block_size, trials - start)
        sample[start:start + size] = evaluate_block(model=model, seed=seed, block=block, size=size)
    return summarize_sample(model=model, sample=sample, seed=seed, block_size=block_size, p=p,
                            n_dig=n_dig)


def run_adaptive(*, model: MeasurementModel, seed: int | None = None, p: float = 0.95,
                 n_dig: int = 2, batch_size: int = 10_000, min_batches: int = 10,
                 max_trials: int = 10_000_000) -> MonteCarloResult:
    """Adaptive Monte Carlo (JCGM 101 §7.9).

    Batches of ``batch_size`` trials are added until twice the standard deviation of
    the mean of the batch values of y, u(y), y_low and y_high (symmetric interval) is
    no larger than the numerical tolerance delta of u(y) for ``n_dig`` significant
    digits.  ``adaptive_converged`` is False if ``max_trials`` was reached first.

    JCGM 101 allows stopping after two batches, where a standard deviation of two
    values is itself uncertain by ~75 %; we require at least ``min_batches``.

    Returns
    -------
    MonteCarloResult
        From all trials of all batches.
    """
    seed = _new_seed(seed)
    if batch_size < 100:
        raise ValueError(f"batch_size must be >= 100, got {batch_size}")
    batches: list[np.ndarray] = []
    stats: list[tuple[float, float, float, float]] = []
    count, mean, m2 = 0, 0.0, 0.0  # moments of all trials so far
    converged = False
    while len(batches) * batch_size < max_trials:
        y = evaluate_block(model=model, seed=seed, block=len(batches), size=batch_size)
        batches.append(y)
        ok = np.sort(y[np.isfinite(y)])
        if ok.size < 2:
            raise ValueError(f"only {ok.size} of {batch_size} trials of a batch succeeded")
        (low, high), _ = coverage_intervals(sorted_sample=ok, p=p)
        stats.append((ok.mean(), ok.std(ddof=1), low, high))
        count, mean, m2 = _merge_moments(count, mean, m2, ok.size, float(ok.mean()),
                                         float(((ok - ok.mean()) ** 2).sum()))
        h = len(stats)
        u_all = math.sqrt(m2 / (count - 1))
        if h < max(2, min_batches) or u_all == 0:
            continue
        # standard deviation of the average of the h batch values, for each of the four
        s = np.std(np.array(stats), axis=0, ddof=1) / math.sqrt(h)
        if 2.0 * s.max() <= numerical_tolerance(standard_uncertainty=u_all, n_dig=n_dig):
            converged = True
            break
    return summarize_sample(model=model, sample=np.concatenate(batches), seed=seed,
                            block_size=batch_size, p=p, n_dig=n_dig, adaptive_converged=converged)


# -- chunked runs --------------------------------------------------------------------------
@dataclass(frozen=True)
class ChunkSummary:
    """Mergeable summary of a chunk of whole blocks of one run.

    Moments are kept as (count, mean, M2) and merged with Chan's formula; quantiles
    from counts on the run's common histogram ``edges`` (values outside are counted in
    ``below``/``above``).
    """

    output: str
    output_unit: str
    seed: int
    block_size: int
    first_block: int
    n_blocks: int
    trials: int
    failed: int
    count: int
    mean: float
    m2: float
    edges: np.ndarray
    counts: np.ndarray
    below: int
    above: int


def histogram_edges(*, pilot: np.ndarray, bins: int = HISTOGRAM_BINS,
                    margin: float = 0.5) -> np.ndarray:
    """Common histogram edges for the chunks of a run, from a pilot sample.

    The pilot's range widened by ``margin`` times itself on each side; with the default
    2^17 bins the resolution is ~1e-5 of the pilot range, far below delta.
    """
    y = pilot[np.isfinite(pilot)]
    if y.size < 2:
        raise ValueError("pilot sample has fewer than 2 successful trials")
    lo, hi = float(y.min()), float(y.max())
    span = hi - lo if hi > lo else max(abs(lo), 1.0) * 1e-9
    return np.linspace(lo - margin * span, hi + margin * span, bins + 1)


def run_chunk(*, model: MeasurementModel, seed: int, first_block: int, n_blocks: int,
              edges: np.ndarray, trials: int | None = None,
              block_size: int = DEFAULT_BLOCK_SIZE) -> ChunkSummary:
    """Evaluate blocks ``first_block .. first_block + n_blocks - 1`` of a run.

    ``trials`` (default ``n_blocks*block_size``) may cut the last block short, for the
    final chunk of a run whose M is not a multiple of ``block_size``.
    """
    total = n_blocks * block_size if trials is None else trials
    if not 0 < total <= n_blocks * block_size:
        raise ValueError(f"trials must be in (0, {n_blocks * block_size}], got {total}")
    count, mean, m2, failed, below, above = 0, 0.0, 0.0, 0, 0, 0
    counts = np.zeros(edges.size - 1, dtype=np.int64)
    for k in range(n_blocks):
        size = min(block_size, total - k * block_size)
        if size <= 0:
            break
        y = evaluate_block(model=model, seed=seed, block=first_block + k, size=size)
        ok = y[np.isfinite(y)]
        failed += size - ok.size
        if ok.size:
            count, mean, m2 = _merge_moments(count, mean, m2, ok.size, float(ok.mean()),
                                             float(((ok - ok.mean()) ** 2).sum()))
        below += int(np.sum(ok < edges[0]))
        above += int(np.sum(ok > edges[-1]))
        counts += np.histogram(ok, bins=edges)[0]
    return ChunkSummary(model.output, model.output_unit, seed, block_size, first_block, n_blocks,
                        total, failed, count, mean, m2, edges, counts, below, above)


def _merge_moments(n_a: int, mean_a: float, m2_a: float, n_b: int, mean_b: float, m2_b: float):
    n = n_a + n_b
    delta = mean_b - mean_a
    return n, mean_a + delta * n_b / n, m2_a + m2_b + delta**2 * n_a * n_b / n


def _quantile_from_cdf(cdf: np.ndarray, edges: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Inverse of the piecewise-linear CDF through (edges, cdf) at ``target`` counts."""
    j = np.clip(np.searchsorted(cdf, target, side="left"), 1, edges.size - 1)
    c0, c1 = cdf[j - 1], cdf[j]
    frac = np.where(c1 > c0, (target - c0) / np.where(c1 > c0, c1 - c0, 1.0), 0.0)
    return edges[j - 1] + frac * (edges[j] - edges[j - 1])


def _coarsen(counts: np.ndarray, edges: np.ndarray, bins: int = 100):
    """About ``bins`` display bins over the occupied part of a fine histogram."""
    occupied = np.flatnonzero(counts)
    lo, hi = (occupied[0], occupied[-1] + 1) if occupied.size else (0, counts.size)
    factor = max(1, -(-(hi - lo) // bins))
    sub = counts[lo:hi]
    sub = np.pad(sub, (0, -sub.size % factor))
    n = sub.size // factor
    return sub.reshape(n, factor).sum(axis=1), edges[lo] + (edges[1] - edges[0]) * factor * np.arange(n + 1)


def merge_chunks(chunks: Sequence[ChunkSummary], *, p: float = 0.95,
                 n_dig: int = 2) -> MonteCarloResult:
    """Merge chunk summaries of one run into a :class:`MonteCarloResult`.

    Chunks must come from the same seed, block size and histogram edges and must not
    overlap.  Quantiles are read from the merged histogram (``exact_quantiles=False``).
    """
    if not chunks:
        raise ValueError("no chunks to merge")
    first = chunks[0]
    blocks: set[int] = set()
    for c in chunks:
        if (c.seed, c.block_size) != (first.seed, first.block_size) or \
                not np.array_equal(c.edges, first.edges):
            raise ValueError("chunks come from different runs (seed, block size or edges differ)")
        span = set(range(c.first_block, c.first_block + c.n_blocks))
        if blocks & span:
            raise ValueError(f"chunks overlap in blocks {sorted(blocks & span)}")
        blocks |= span
    count, mean, m2 = 0, 0.0, 0.0
    for c in chunks:
        if c.count:
            count, mean, m2 = _merge_moments(count, mean, m2, c.count, c.mean, c.m2)
    trials = sum(c.trials for c in chunks)
    failed = sum(c.failed for c in chunks)
    if count < 2:
        raise ValueError(f"only {count} of {trials} Monte Carlo trials succeeded")
    u = math.sqrt(m2 / (count - 1))
    counts = np.sum([c.counts for c in chunks], axis=0)
    below, above = sum(c.below for c in chunks), sum(c.above for c in chunks)
    edges = first.edges
    cdf = below + np.concatenate([[0], np.cumsum(counts)])
    lo_rank, hi_rank = _symmetric_ranks(count, p)
    # rank r (0-based) sits at cumulative count r + 1/2 of the piecewise-linear CDF
    targets = np.array([lo_rank + 0.5, hi_rank + 0.5])
    if targets[0] < below or targets[1] > count - above:
        raise ValueError("coverage interval lies outside the histogram range; widen the edges")
    interval = tuple(float(v) for v in _quantile_from_cdf(cdf, edges, targets))
    # shortest interval: from every edge as lower end, the upper end holding p*count more
    need = p * count
    start = np.flatnonzero(cdf + need <= cdf[-1])
    upper = _quantile_from_cdf(cdf, edges, cdf[start] + need)
    best = int(np.argmin(upper - edges[start]))
    shortest = (float(edges[start[best]]), float(upper[best]))
    display, display_edges = _coarsen(counts, edges)
    return MonteCarloResult(
        output=first.output, output_unit=first.output_unit, trials=trials, failed=failed,
        mean=mean, standard_uncertainty=u, coverage_probability=p, interval=interval,
        shortest_interval=shortest, seed=first.seed, block_size=first.block_size,
        numerical_tolerance=numerical_tolerance(standard_uncertainty=u, n_dig=n_dig) if u > 0
        else 0.0, n_dig=n_dig, adaptive_converged=None, exact_quantiles=False,
        histogram_counts=display, histogram_edges=display_edges,
        software_version=software_version())


def run_chunked(*, model: MeasurementModel, trials: int, seed: int | None = None,
                chunk_blocks: int = 10, block_size: int = DEFAULT_BLOCK_SIZE, p: float = 0.95,
                n_dig: int = 2, bins: int = HISTOGRAM_BINS) -> MonteCarloResult:
    """A run split into chunks of ``chunk_blocks`` blocks, evaluated here in turn.

    Shows the distributed protocol: block 0 is the pilot that fixes the histogram
    edges, each chunk is summarised by :func:`run_chunk` (what a worker returns) and
    the summaries are merged.  Memory stays at one block plus the histograms.
    """
    seed = _new_seed(seed)
    edges = histogram_edges(pilot=evaluate_block(model=model, seed=seed, block=0,
                                                 size=min(block_size, trials)), bins=bins)
    n_blocks = -(-trials // block_size)
    chunks = []
    for first in range(0, n_blocks, chunk_blocks):
        nb = min(chunk_blocks, n_blocks - first)
        chunk_trials = min(nb * block_size, trials - first * block_size)
        chunks.append(run_chunk(model=model, seed=seed, first_block=first, n_blocks=nb,
                                edges=edges, trials=chunk_trials, block_size=block_size))
    return merge_chunks(chunks, p=p, n_dig=n_dig)


# -- GUM validation (JCGM 101 §8) ----------------------------------------------------------
@dataclass(frozen=True)
class GumValidation:
    """Comparison of the GUM interval y +- U_p with the Monte Carlo interval.

    ``validated`` is True when d_low = |y - U_p - y_low| and d_high = |y + U_p - y_high|
    are both <= ``tolerance`` (delta of the GUM u(y) to ``n_dig`` digits).
    """

    d_low: float
    d_high: float
    tolerance: float
    validated: bool
    gum_interval: tuple[float, float]
    monte_carlo_interval: tuple[float, float]


def validate_gum(*, estimate: float, standard_uncertainty: float, expanded_uncertainty: float,
                 mc: MonteCarloResult, n_dig: int = 2) -> GumValidation:
    """Validate a GUM result against Monte Carlo (JCGM 101 §8.2).

    Parameters
    ----------
    estimate, standard_uncertainty, expanded_uncertainty : float
        GUM y, u_c(y) and U_p for the same coverage probability as ``mc``.
    mc : MonteCarloResult
        Its probabilistically symmetric interval is compared.
    n_dig : int
        Significant digits of u_c(y) defining the tolerance delta.
    """
    delta = numerical_tolerance(standard_uncertainty=standard_uncertainty, n_dig=n_dig)
    low, high = mc.interval
    d_low = abs(estimate - expanded_uncertainty - low)
    d_high = abs(estimate + expanded_uncertainty - high)
    return GumValidation(d_low, d_high, delta, bool(d_low <= delta and d_high <= delta),
                         (estimate - expanded_uncertainty, estimate + expanded_uncertainty),
                         (low, high))
