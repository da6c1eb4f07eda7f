"""Time records: segmentation, merging, screening and ambient survey (SCIENCE.md §5).

All arrays are 1-D numpy arrays unless stated; times are seconds as float
(UTC epoch seconds for anything that depends on the time of day).

Screening rules never drop data silently: each returns a :class:`Screening`
with the updated step index (excluded samples set to −1), the indices it
excluded and one reason per excluded sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "AmbientSurvey",
    "CurrentSteps",
    "MergedRecord",
    "Screening",
    "StepStatistics",
    "ambient_survey",
    "detect_current_steps",
    "merge_records",
    "screen_by_current",
    "screen_outliers_mad",
    "screen_quality",
    "segment_by_schedule",
    "step_statistics",
]

_MAD_TO_SIGMA = 1.482602218505602  # 1/Φ⁻¹(3/4): MAD of a normal sample → σ


def _vector(name, x, *, dtype=float):
    a = np.asarray(x, dtype=dtype)
    if a.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {a.shape}")
    return a


def _same_length(n, **arrays):
    for name, a in arrays.items():
        if len(a) != n:
            raise ValueError(f"{name} has length {len(a)}, expected {n}")


# --- segmentation --------------------------------------------------------------------------


def segment_by_schedule(*, time_s, step_start_s, step_end_s, dead_band_s) -> np.ndarray:
    """Assign each sample to a commanded step, dropping a dead band after each switch.

    Sample i belongs to step k when
    ``step_start_s[k] + dead_band_s <= time_s[i] < step_end_s[k]``.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        Sample times in s (any order).
    step_start_s, step_end_s : array_like, shape (n_steps,)
        Commanded switching times in s; steps sorted and non-overlapping
        (``step_end_s[k] <= step_start_s[k+1]``).
    dead_band_s : float or array_like, shape (n_steps,)
        Settling time dropped after each switch (eddy currents, source
        settling), s, ≥ 0.

    Returns
    -------
    ndarray of int, shape (n,)
        Step index per sample; −1 in a dead band or outside every step.
    """
    t = _vector("time_s", time_s)
    start = _vector("step_start_s", step_start_s)
    end = _vector("step_end_s", step_end_s)
    _same_length(len(start), step_end_s=end)
    dead = np.broadcast_to(np.asarray(dead_band_s, dtype=float), start.shape)
    if np.any(dead < 0):
        raise ValueError("dead_band_s must be non-negative")
    if np.any(end <= start):
        k = int(np.flatnonzero(end <= start)[0])
        raise ValueError(f"step {k} ends at {end[k]} s, not after its start {start[k]} s")
    if np.any(start[1:] < end[:-1]):
        k = int(np.flatnonzero(start[1:] < end[:-1])[0])
        raise ValueError(f"steps {k} and {k + 1} overlap or are not sorted by time")
    k = np.searchsorted(start, t, side="right") - 1
    kk = np.maximum(k, 0)
    inside = (k >= 0) & (t < end[kk]) & (t >= start[kk] + dead[kk])
    return np.where(inside, kk, -1).astype(np.intp)


@dataclass(frozen=True)
class StepStatistics:
    """Per-step statistics from :func:`step_statistics`.

    Attributes
    ----------
    mean : ndarray, shape (n_steps,)
        Mean value per step; NaN where ``count == 0``.
    std : ndarray, shape (n_steps,)
        Sample standard deviation (ddof = 1); NaN where ``count < 2``.
    count : ndarray of int, shape (n_steps,)
        Number of samples used.
    mid_time_s : ndarray, shape (n_steps,)
        Mean time of the samples used (the time the mean refers to); NaN
        where ``count == 0``.
    """

    mean: np.ndarray
    std: np.ndarray
    count: np.ndarray
    mid_time_s: np.ndarray

    @property
    def standard_error(self) -> np.ndarray:
        """std/√count, the type-A uncertainty of the mean for uncorrelated samples."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.std / np.sqrt(self.count)


def step_statistics(*, time_s, values, step_index, n_steps) -> StepStatistics:
    """Mean, standard deviation, count and mean time of the samples in each step.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        Sample times in s.
    values : array_like, shape (n,)
        Samples (nT, A, V, ...); must be finite where ``step_index >= 0``.
    step_index : array_like of int, shape (n,)
        From :func:`segment_by_schedule` or a screening; −1 is ignored.
    n_steps : int
        Number of steps (length of the outputs).

    Returns
    -------
    StepStatistics
    """
    t = _vector("time_s", time_s)
    v = _vector("values", values)
    idx = _vector("step_index", step_index, dtype=np.intp)
    _same_length(len(t), values=v, step_index=idx)
    n_steps = int(n_steps)
    if n_steps < 0:
        raise ValueError("n_steps must be non-negative")
    if np.any(idx >= n_steps):
        raise ValueError(f"step_index contains {int(idx.max())} >= n_steps = {n_steps}")
    use = idx >= 0
    k, v, t = idx[use], v[use], t[use]
    if not np.all(np.isfinite(v)):
        raise ValueError("values contain non-finite samples inside steps; screen them first")
    count = np.bincount(k, minlength=n_steps)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(k, weights=v, minlength=n_steps) / count
        # Two-pass variance: fields of ~5e4 nT with sub-nT scatter would lose
        # digits in E[x²] − E[x]².
        ss = np.bincount(k, weights=(v - mean[k]) ** 2, minlength=n_steps)
        std = np.sqrt(ss / (count - 1))
        mid = np.bincount(k, weights=t, minlength=n_steps) / count
    std[count < 2] = np.nan
    return StepStatistics(mean=mean, std=std, count=count, mid_time_s=mid)


# --- screening -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Screening:
    """Outcome of a screening rule.

    Attributes
    ----------
    step_index : ndarray of int, shape (n,)
        Updated step index; excluded samples are −1.
    excluded_index : ndarray of int, shape (k,)
        Sample indices excluded by this rule.
    excluded_step : ndarray of int, shape (k,)
        The step each excluded sample belonged to.
    reason : tuple of str, length k
        Why each sample was excluded (values and thresholds).
    rule : str
        The rule as applied, for the record.
    untested_steps : ndarray of int
        Steps the rule could not assess (e.g. too few samples).
    """

    step_index: np.ndarray
    excluded_index: np.ndarray
    excluded_step: np.ndarray
    reason: tuple[str, ...]
    rule: str
    untested_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))


def _screening(step_index, bad, reasons, rule, untested=None):
    excluded = np.flatnonzero(bad)
    new = step_index.copy()
    new[excluded] = -1
    return Screening(
        step_index=new,
        excluded_index=excluded,
        excluded_step=step_index[excluded],
        reason=tuple(reasons(excluded)),
        rule=rule,
        untested_steps=np.zeros(0, dtype=np.intp) if untested is None else untested,
    )


def screen_by_current(*, step_index, current_a, step_current_a, tolerance_a) -> Screening:
    """Confirm the commanded steps with the measured currents.

    A sample is excluded when the measured current differs from the step's
    commanded current by more than ``tolerance_a`` (source not settled,
    wrong polarity, a step that did not happen).

    Parameters
    ----------
    step_index : array_like of int, shape (n,)
    current_a : array_like, shape (n,) or (n, m)
        Measured currents in A (m coils).
    step_current_a : array_like, shape (n_steps,) or (n_steps, m)
        Commanded currents in A.
    tolerance_a : float or array_like, shape (m,)
        Accepted |measured − commanded| in A.

    Returns
    -------
    Screening
    """
    idx = _vector("step_index", step_index, dtype=np.intp)
    meas = np.asarray(current_a, dtype=float)
    cmd = np.asarray(step_current_a, dtype=float)
    meas2 = meas.reshape(len(meas), -1)
    cmd2 = cmd.reshape(len(cmd), -1)
    _same_length(len(idx), current_a=meas2)
    if meas2.shape[1] != cmd2.shape[1]:
        raise ValueError("current_a and step_current_a have different numbers of coils")
    if np.any(idx >= len(cmd2)):
        raise ValueError("step_index refers to a step beyond step_current_a")
    tol = np.broadcast_to(np.asarray(tolerance_a, dtype=float), (meas2.shape[1],))
    if np.any(tol <= 0):
        raise ValueError("tolerance_a must be positive")
    use = idx >= 0
    dev = np.zeros_like(meas2)
    dev[use] = meas2[use] - cmd2[idx[use]]
    bad = use & (np.any(~(np.abs(dev) <= tol), axis=1))  # NaN current counts as a mismatch

    def reasons(ex):
        for i in ex:
            coil = int(np.argmax(~(np.abs(dev[i]) <= tol)))
            yield (f"coil {coil}: measured {meas2[i, coil]:.6g} A, commanded "
                   f"{cmd2[idx[i], coil]:.6g} A, |difference| > {tol[coil]:.3g} A")

    return _screening(idx, bad, reasons,
                      f"exclude samples with |I_measured − I_commanded| > {tol.tolist()} A")


def screen_quality(*, step_index, quality, min_time_digit: int = 7,
                   min_signal_digit: int = 7) -> Screening:
    """Exclude scalar-magnetometer readings with a poor GSM-19-style quality number.

    The GSM-19/GSM-90 quality number is two digits XY: X (0–9) grows with the
    accomplished measurement time (a short signal means a strong gradient),
    Y (0–9) with the signal amplitude (9 optimal, 0 unacceptable). The rule
    keeps a reading when X ≥ ``min_time_digit`` and Y ≥ ``min_signal_digit``;
    the default 7/7 is a lab policy for a quiet calibration site, where 99 is
    normal.

    Parameters
    ----------
    step_index : array_like of int, shape (n,)
    quality : array_like of int, shape (n,)
        Quality numbers 0–99.
    min_time_digit, min_signal_digit : int
        Thresholds for X and Y (0–9).

    Returns
    -------
    Screening
    """
    idx = _vector("step_index", step_index, dtype=np.intp)
    q = _vector("quality", quality, dtype=float)
    _same_length(len(idx), quality=q)
    if not (0 <= min_time_digit <= 9 and 0 <= min_signal_digit <= 9):
        raise ValueError("quality digit thresholds must lie in 0..9")
    valid = (q >= 0) & (q <= 99) & (q == np.round(q))
    if not np.all(valid):
        raise ValueError(f"quality must be integers 0..99, got e.g. {q[~valid][0]}")
    x, y = q // 10, q % 10
    bad = (idx >= 0) & ((x < min_time_digit) | (y < min_signal_digit))

    def reasons(ex):
        for i in ex:
            yield f"quality {int(q[i]):02d}: X={int(x[i])}, Y={int(y[i])}"

    return _screening(idx, bad, reasons,
                      f"keep quality XY with X >= {min_time_digit} and Y >= {min_signal_digit}")


def _group_median(values, groups, n_groups):
    """Median of ``values`` per group (groups ≥ 0), NaN for empty groups; vectorised."""
    order = np.lexsort((values, groups))
    v = values[order]
    count = np.bincount(groups, minlength=n_groups)
    start = np.cumsum(count) - count
    med = np.full(n_groups, np.nan)
    ok = count > 0
    lo = start[ok] + (count[ok] - 1) // 2
    hi = start[ok] + count[ok] // 2
    med[ok] = 0.5 * (v[lo] + v[hi])
    return med


def screen_outliers_mad(*, values, step_index, n_steps, threshold: float = 3.5,
                        min_count: int = 5, min_scale: float = 0.0) -> Screening:
    """Robust outlier rejection within each step (median / MAD).

    Within a step with at least ``min_count`` samples, a sample is excluded
    when ``|x − median| / max(1.4826·MAD, min_scale) > threshold`` (the
    modified z-score of Iglewicz & Hoaglin; 3.5 by default). ``min_scale``
    (e.g. the instrument resolution) keeps quantised records with MAD = 0 from
    rejecting every sample that differs by one digit. Steps with fewer samples
    are not tested and are listed in ``untested_steps``.

    Parameters
    ----------
    values : array_like, shape (n,)
    step_index : array_like of int, shape (n,)
    n_steps : int
    threshold : float
        Modified z-score above which a sample is excluded.
    min_count : int
        Minimum samples in a step for the rule to apply (≥ 3).
    min_scale : float
        Floor for the robust scale, in the units of ``values``.

    Returns
    -------
    Screening
    """
    v = _vector("values", values)
    idx = _vector("step_index", step_index, dtype=np.intp)
    _same_length(len(idx), values=v)
    if not threshold > 0:
        raise ValueError("threshold must be positive")
    if min_count < 3:
        raise ValueError("min_count must be at least 3 for a median/MAD to mean anything")
    if np.any(idx >= n_steps):
        raise ValueError(f"step_index contains {int(idx.max())} >= n_steps = {n_steps}")
    use = np.flatnonzero(idx >= 0)
    k = idx[use]
    med = _group_median(v[use], k, n_steps)
    dev = np.abs(v[use] - med[k])
    scale = np.maximum(_MAD_TO_SIGMA * _group_median(dev, k, n_steps), min_scale)
    count = np.bincount(k, minlength=n_steps)
    tested = count >= min_count
    z = np.full(len(v), np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        # Scale 0 (all equal): a sample at the median is fine, any other is out.
        z[use] = np.where(dev == 0, 0.0, dev / scale[k])
    bad = np.zeros(len(v), dtype=bool)
    bad[use] = tested[k] & ~(z[use] <= threshold)  # z = inf (scale 0) also excluded

    def reasons(ex):
        for i in ex:
            s = idx[i]
            yield (f"step {s}: value {v[i]:.6g} is {z[i]:.3g} robust σ from the step median "
                   f"{med[s]:.6g} (σ = 1.4826·MAD = {scale[s]:.3g}) > {threshold}")

    untested = np.flatnonzero((count > 0) & ~tested)
    return _screening(idx, bad, reasons,
                      f"within each step of >= {min_count} samples exclude |x − median| > "
                      f"{threshold}·max(1.4826·MAD, {min_scale})", untested)


# --- merging -------------------------------------------------------------------------------


@dataclass(frozen=True)
class MergedRecord:
    """Source values brought onto the target time base by :func:`merge_records`.

    Attributes
    ----------
    values : ndarray, shape (n,) or (n, m)
        Merged values; NaN where unmatched.
    matched : ndarray of bool, shape (n,)
    gap_s : ndarray, shape (n,)
        'nearest': |Δt| to the source sample used; 'linear': length of the
        bracketing source interval (0 for an exact timestamp match); inf where
        no source sample exists on the needed side.
    unmatched_index : ndarray of int
        Target samples with no valid source value (reported, not hidden).
    """

    values: np.ndarray
    matched: np.ndarray
    gap_s: np.ndarray
    unmatched_index: np.ndarray


def merge_records(*, time_s, source_time_s, source_values, max_gap_s: float,
                  method: str = "nearest", source_offset_s: float = 0.0) -> MergedRecord:
    """Merge a separately logged instrument onto another record by timestamp.

    The PTB case: the voltmeter log (shunt voltage) merged onto the
    magnetometer log afterwards.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        Target times in s (e.g. magnetometer samples).
    source_time_s : array_like, shape (m,)
        Source times in s, strictly increasing.
    source_values : array_like, shape (m,) or (m, k)
        Source samples.
    max_gap_s : float
        'nearest': largest accepted |Δt|; 'linear': longest source interval to
        interpolate across (no interpolation over logging holes).
    method : {'nearest', 'linear'}
    source_offset_s : float
        Clock correction added to ``source_time_s`` (source clock behind the
        target clock by this many seconds).

    Returns
    -------
    MergedRecord
    """
    t = _vector("time_s", time_s)
    ts = _vector("source_time_s", source_time_s) + float(source_offset_s)
    vs = np.asarray(source_values, dtype=float)
    if len(vs) != len(ts):
        raise ValueError(f"source_values has length {len(vs)}, expected {len(ts)}")
    if len(ts) == 0:
        raise ValueError("source record is empty")
    if np.any(np.diff(ts) <= 0):
        raise ValueError("source_time_s must be strictly increasing")
    if not max_gap_s >= 0:
        raise ValueError("max_gap_s must be non-negative")
    m = len(ts)
    if method == "nearest":
        j = np.searchsorted(ts, t)
        left = np.clip(j - 1, 0, m - 1)
        right = np.clip(j, 0, m - 1)
        use_right = np.abs(ts[right] - t) < np.abs(t - ts[left])  # ties go to the earlier sample
        jj = np.where(use_right, right, left)
        gap = np.abs(t - ts[jj])
        matched = gap <= max_gap_s
        values = vs[jj].astype(float)
    elif method == "linear":
        j = np.searchsorted(ts, t, side="right")
        left = np.clip(j - 1, 0, m - 1)
        right = np.clip(j, 0, m - 1)
        exact = ts[left] == t
        bracketed = (j >= 1) & (j <= m - 1)
        gap = np.where(exact, 0.0, np.where(bracketed, ts[right] - ts[left], np.inf))
        matched = exact | (bracketed & (gap <= max_gap_s))
        span = np.where(bracketed & ~exact, ts[right] - ts[left], 1.0)
        w = np.where(bracketed & ~exact, (t - ts[left]) / span, 0.0)
        w = w.reshape((-1,) + (1,) * (vs.ndim - 1))
        values = (1 - w) * vs[left] + w * vs[right]
    else:
        raise ValueError(f"method must be 'nearest' or 'linear', got {method!r}")
    values[~matched] = np.nan
    return MergedRecord(values=values, matched=matched, gap_s=gap,
                        unmatched_index=np.flatnonzero(~matched))


# --- ambient survey ------------------------------------------------------------------------


@dataclass(frozen=True)
class AmbientSurvey:
    """Ambient-field noise survey from :func:`ambient_survey`.

    The peak-to-peak variation pp of a window is taken as the full width of a
    **rectangular** distribution of the ambient field during a measurement
    of that length: half-width a = pp/2, u(B) = a/√3 = pp/(2√3).

    Attributes
    ----------
    window_start_s : ndarray, shape (w,)
        Start of each window (aligned to multiples of ``window_s``).
    peak_to_peak_nt : ndarray, shape (w,)
    count : ndarray of int, shape (w,)
        Samples per window.
    u_field_nt : ndarray, shape (w,)
        pp/(2√3) per window.
    skipped_window_start_s : ndarray
        Windows with fewer than ``min_samples`` samples (not used).
    hourly_median_pp_nt : ndarray, shape (24,)
        Median window pp by local hour of day (window start); NaN without data.
    hourly_count : ndarray of int, shape (24,)
        Windows per hour.
    window_s : float
    """

    window_start_s: np.ndarray
    peak_to_peak_nt: np.ndarray
    count: np.ndarray
    u_field_nt: np.ndarray
    skipped_window_start_s: np.ndarray
    hourly_median_pp_nt: np.ndarray
    hourly_count: np.ndarray
    window_s: float

    @property
    def median_peak_to_peak_nt(self) -> float:
        return float(np.median(self.peak_to_peak_nt))

    @property
    def max_peak_to_peak_nt(self) -> float:
        return float(np.max(self.peak_to_peak_nt))

    @property
    def u_field_typical_nt(self) -> float:
        """u(B) from the median window, pp/(2√3), nT."""
        return self.median_peak_to_peak_nt / (2 * np.sqrt(3))

    @property
    def u_field_worst_nt(self) -> float:
        """u(B) from the worst window, nT (conservative budget input)."""
        return self.max_peak_to_peak_nt / (2 * np.sqrt(3))

    @property
    def quietest_hour(self) -> int:
        """Local hour (0–23) with the lowest median pp."""
        return int(np.nanargmin(self.hourly_median_pp_nt))


def ambient_survey(*, time_s, field_nt, window_s: float = 300.0, min_samples: int = 10,
                   utc_offset_s: float = 0.0) -> AmbientSurvey:
    """Peak-to-peak ambient variation in fixed windows, and its hour-of-day profile.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        UTC epoch seconds.
    field_nt : array_like, shape (n,)
        Scalar (total-field) record in nT, finite.
    window_s : float
        Window length in s (5 minutes by default).
    min_samples : int
        Windows with fewer samples are skipped and reported.
    utc_offset_s : float
        Added to UTC for the local hour of day (the thesis's 01:00–04:00 is
        local time).

    Returns
    -------
    AmbientSurvey
    """
    t = _vector("time_s", time_s)
    b = _vector("field_nt", field_nt)
    _same_length(len(t), field_nt=b)
    if len(t) == 0:
        raise ValueError("empty record")
    if not window_s > 0:
        raise ValueError("window_s must be positive")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(b))):
        raise ValueError("time_s and field_nt must be finite")
    order = np.argsort(t, kind="stable")
    t, b = t[order], b[order]
    w = np.floor(t / window_s).astype(np.int64)
    first = np.flatnonzero(np.r_[True, w[1:] != w[:-1]])
    count = np.diff(np.r_[first, len(t)])
    pp = np.maximum.reduceat(b, first) - np.minimum.reduceat(b, first)
    start = w[first] * window_s
    keep = count >= min_samples
    if not np.any(keep):
        raise ValueError(f"no window has at least {min_samples} samples")
    start_k, pp_k, count_k = start[keep], pp[keep], count[keep]
    hour = (np.floor((start_k + utc_offset_s) / 3600.0) % 24).astype(int)
    hourly = np.full(24, np.nan)
    hourly_count = np.bincount(hour, minlength=24)
    for h in np.flatnonzero(hourly_count):
        hourly[h] = np.median(pp_k[hour == h])
    return AmbientSurvey(
        window_start_s=start_k,
        peak_to_peak_nt=pp_k,
        count=count_k,
        u_field_nt=pp_k / (2 * np.sqrt(3)),
        skipped_window_start_s=start[~keep],
        hourly_median_pp_nt=hourly,
        hourly_count=hourly_count,
        window_s=float(window_s),
    )


# --- steps from the measured current ---------------------------------------------------------


@dataclass(frozen=True)
class CurrentSteps:
    """Steps found in a measured current by :func:`detect_current_steps`.

    Attributes
    ----------
    level_a : ndarray, shape (k,)
        The level (one of ``levels_a``) of each step, A.
    first_index : ndarray of int, shape (k,)
        First sample of each step.
    stop_index : ndarray of int, shape (k,)
        One past the last sample at the step's level (the first sample after it, or n).
    step_index : ndarray of int, shape (n,)
        Step per sample; −1 for samples at no level, not measured (NaN), or in a run
        that was too short.
    repetition : ndarray of int, shape (k,)
        Repetition label per step: consecutive excitation (non-zero) steps form one
        repetition; a zero step belongs to the repetition that follows it (a closing
        zero step to the last one), as in a planned sequence (thesis Table 8).
    short_runs : tuple of (int, int, float)
        ``(first_index, count, level_a)`` of each run at a level too short to count as a
        step (e.g. a reading caught at zero while the current reversed), listed, not hidden.
    unclassified : int
        Samples at no level (transitions, a current outside every tolerance, NaN).
    """

    level_a: np.ndarray
    first_index: np.ndarray
    stop_index: np.ndarray
    step_index: np.ndarray
    repetition: np.ndarray
    short_runs: tuple[tuple[int, int, float], ...]
    unclassified: int


def detect_current_steps(*, current_a, levels_a, tolerance_a: float,
                         min_samples: int = 3) -> CurrentSteps:
    """Find the excitation steps of a record from its measured current (level detection).

    Each sample is assigned to the nearest of ``levels_a`` when within ``tolerance_a`` of
    it. A run of at least ``min_samples`` consecutive measured samples at one level is a
    step; shorter runs and samples at no level (a switch in progress) separate steps but
    do not make one. Samples without a current (NaN, e.g. a hole in the current log) are
    skipped: they neither split a step nor belong to one.

    Parameters
    ----------
    current_a : array_like, shape (n,)
        Measured current in A, in time order; NaN where not measured.
    levels_a : array_like, shape (m,)
        The nominal levels of the sequence in A, e.g. ``[0, +I, −I]``; distinct.
    tolerance_a : float
        Accepted |measured − level| in A; less than half the smallest level spacing.
    min_samples : int
        Fewest samples a step may have (≥ 1).

    Returns
    -------
    CurrentSteps
    """
    current = _vector("current_a", current_a)
    levels = _vector("levels_a", levels_a)
    if len(levels) == 0 or not np.all(np.isfinite(levels)):
        raise ValueError("levels_a must hold at least one finite level")
    spacing = np.diff(np.sort(levels))
    if np.any(spacing == 0):
        raise ValueError("levels_a must be distinct")
    if not tolerance_a > 0:
        raise ValueError("tolerance_a must be positive")
    if len(spacing) and not tolerance_a < spacing.min() / 2:
        raise ValueError(f"tolerance_a ({tolerance_a} A) must be less than half the smallest "
                         f"level spacing ({spacing.min()} A)")
    if min_samples < 1:
        raise ValueError("min_samples must be at least 1")
    n = len(current)
    measured = np.flatnonzero(np.isfinite(current))  # NaN: not measured, does not split
    distance = np.abs(current[measured, None] - levels[None, :])
    nearest = np.argmin(distance, axis=1)
    level_of = np.where(distance[np.arange(len(measured)), nearest] <= tolerance_a, nearest, -1)
    # Runs of equal classification among the measured samples.
    edges = np.flatnonzero(np.diff(level_of)) + 1
    run_start = np.r_[0, edges].astype(np.intp) if len(measured) else np.zeros(0, np.intp)
    run_stop = np.r_[edges, len(measured)].astype(np.intp) if len(measured) else \
        np.zeros(0, np.intp)
    run_level = level_of[run_start]
    run_length = run_stop - run_start
    short = (run_level >= 0) & (run_length < min_samples)
    short_runs = tuple((int(measured[a]), int(c), float(levels[lv]))
                       for a, c, lv in zip(run_start[short], run_length[short], run_level[short]))
    keep = (run_level >= 0) & ~short
    first_index = measured[run_start[keep]]
    stop_index = measured[run_stop[keep] - 1] + 1
    level_a = levels[run_level[keep]]
    step_index = np.full(n, -1, dtype=np.intp)
    for k, (a, b) in enumerate(zip(run_start[keep], run_stop[keep])):
        step_index[measured[a:b]] = k
    # Repetitions: each group of consecutive excitation steps is one; zero steps join the
    # group after them, a closing zero step the group before.
    excitation = level_a != 0
    group = np.cumsum(excitation & ~np.r_[False, excitation[:-1]]) - 1
    repetition = np.where(excitation, group, group + 1)
    if len(level_a):
        repetition = np.minimum(repetition, max(int(group.max()), 0))
    return CurrentSteps(
        level_a=level_a,
        first_index=first_index,
        stop_index=stop_index,
        step_index=step_index,
        repetition=repetition.astype(np.intp),
        short_runs=short_runs,
        unclassified=int(np.sum(level_of < 0)) + n - len(measured),
    )
