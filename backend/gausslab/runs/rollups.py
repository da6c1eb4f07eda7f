"""Rollups: a complete time record summarised once, so that its overview is cheap.

Samples never change, so once a run's record is complete (acquired, imported, or ended) its
M4 summary over fine time buckets — per bucket the first, the lowest, the highest and the
last sample — is computed once and stored. A decimated overview of the whole record is
then the M4 of those summaries: coarse buckets made of whole fine buckets give exactly the
points M4 over the raw samples gives (the first of the first fine bucket, the lowest of
the lowest, …), from ≤ :data:`FINE_BUCKETS` rows instead of every sample.

Fine buckets are aligned to the Unix epoch with a power-of-two width in µs chosen per run,
so that coarse buckets of any width that is a multiple of it line up with them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import numpy as np
from sqlalchemy import delete, select, text
from sqlalchemy.orm import Session

from gausslab.runs.models import Sample, SampleRollup

#: at most this many fine buckets per channel
FINE_BUCKETS = 20_000
#: channels with fewer samples are not rolled up: their raw decimation is already fast
MIN_SAMPLES = 20_000

_EPOCH, _ONE_US = datetime(1970, 1, 1, tzinfo=UTC), timedelta(microseconds=1)
_PG_EPOCH_US = 946_684_800 * 1_000_000  # 2000-01-01, PostgreSQL's binary time origin
_BINARY_ROW = np.dtype([("n", ">i2"), ("l1", ">i4"), ("t", ">i8"), ("l2", ">i4"), ("v", ">f8")])
_BINARY_HEADER = 19  # signature, flags, extension length
_COPY_CHANNEL = ("COPY (SELECT time, value FROM samples WHERE run_id = %s AND channel = %s "
                 "ORDER BY time, id) TO STDOUT (FORMAT BINARY)")


def channel_arrays(session: Session, run_id: int, channel: str) -> tuple[np.ndarray, np.ndarray]:
    """(time in µs since the Unix epoch, value) of a channel's samples in time order."""
    connection = session.connection()
    if connection.dialect.name == "postgresql":
        # Binary COPY parsed as one structured array: no Python object per sample.
        with (connection.connection.driver_connection.cursor() as cursor,
              cursor.copy(_COPY_CHANNEL, (run_id, channel)) as copy):
            data = b"".join(bytes(chunk) for chunk in copy)
        count = (len(data) - _BINARY_HEADER - 2) // _BINARY_ROW.itemsize
        rows = np.frombuffer(data, dtype=_BINARY_ROW, offset=_BINARY_HEADER, count=count)
        return rows["t"].astype(np.int64) + _PG_EPOCH_US, rows["v"].astype(float)
    result = session.execute(
        select(Sample.time, Sample.value)
        .where(Sample.run_id == run_id, Sample.channel == channel)
        .order_by(Sample.time, Sample.id)).all()
    time_us = np.array([(t.astimezone(UTC) - _EPOCH) // _ONE_US for t, _ in result],
                       dtype=np.int64)
    return time_us, np.array([v for _, v in result], dtype=float)


def _fine_width_us(span_us: int) -> int:
    return 1 << max(0, math.ceil(math.log2(max(span_us, 1) / FINE_BUCKETS)))


#: one fine bucket: its index (time_us // width_us), sample count and M4 points
BUCKET = np.dtype([("bucket", "<i8"), ("n", "<i8"),
                   ("t_first", "<i8"), ("v_first", "<f8"), ("t_min", "<i8"), ("v_min", "<f8"),
                   ("t_max", "<i8"), ("v_max", "<f8"), ("t_last", "<i8"), ("v_last", "<f8")])


def _m4(group: np.ndarray, first, low, high, last) -> np.ndarray:
    """M4 of consecutive rows sharing ``group`` (sorted); each of ``first``, ``low``,
    ``high``, ``last`` a (time, value) pair of arrays over the rows. Per group: the first,
    the lowest (earliest on ties), the highest (earliest on ties) and the last, as
    :data:`BUCKET` records."""
    start = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
    stop = np.r_[start[1:], len(group)] - 1
    lo = np.lexsort((low[0], low[1], group))[start]  # lowest value, then earliest
    hi = np.lexsort((high[0], -high[1], group))[start]
    out = np.empty(len(start), dtype=BUCKET)
    out["bucket"], out["n"] = group[start], stop - start + 1
    for name, (t, v), at in (("first", first, start), ("min", low, lo), ("max", high, hi),
                             ("last", last, stop)):
        out[f"t_{name}"], out[f"v_{name}"] = t[at], v[at]
    return out


def build(session: Session, run_id: int) -> int:
    """Compute and store the rollups of a complete record (replacing any); returns the
    number of fine buckets stored. Channels under :data:`MIN_SAMPLES` are skipped."""
    session.execute(delete(SampleRollup).where(SampleRollup.run_id == run_id))
    channels = session.scalars(
        text("SELECT channel FROM samples WHERE run_id = :r GROUP BY channel "
             "HAVING count(*) >= :n"), {"r": run_id, "n": MIN_SAMPLES}).all()
    arrays = {c: channel_arrays(session, run_id, c) for c in channels}
    if not arrays:
        return 0
    first = min(int(t[0]) for t, _ in arrays.values())
    last = max(int(t[-1]) for t, _ in arrays.values())
    width = _fine_width_us(last - first)  # one width per run: channels share buckets
    stored = 0
    for channel, (time_us, values) in arrays.items():
        sample = (time_us, values)
        buckets = _m4(time_us // width, sample, sample, sample, sample)
        session.add(SampleRollup(run_id=run_id, channel=channel, width_us=width,
                                 buckets=buckets.tobytes()))
        stored += len(buckets)
    session.flush()
    return stored


@dataclass(frozen=True)
class Overview:
    origin_us: int  # coarse bucket k holds origin + k·width <= t < origin + (k+1)·width
    width_us: int
    n_samples: int
    time_us: np.ndarray  # the points, in time order
    value: np.ndarray


def overview(session: Session, run_id: int, channel: str, *, lo_us: int, hi_us: int,
             buckets: int) -> Overview | None:
    """M4 of the whole record of ``channel`` in at most ``buckets`` coarse buckets from
    ``lo_us`` to ``hi_us``, from its rollups; None when it has none."""
    rollup = session.get(SampleRollup, (run_id, channel))
    if rollup is None:
        return None
    fine = np.frombuffer(rollup.buckets, dtype=BUCKET)
    origin = lo_us // rollup.width_us * rollup.width_us
    width = math.ceil(max(hi_us - origin + 1, 1) / buckets / rollup.width_us) * rollup.width_us
    coarse = _m4((fine["bucket"] * rollup.width_us - origin) // width,
                 (fine["t_first"], fine["v_first"]), (fine["t_min"], fine["v_min"]),
                 (fine["t_max"], fine["v_max"]), (fine["t_last"], fine["v_last"]))
    time_us = np.concatenate([coarse[f"t_{k}"] for k in ("first", "min", "max", "last")])
    value = np.concatenate([coarse[f"v_{k}"] for k in ("first", "min", "max", "last")])
    time_us, keep = np.unique(time_us, return_index=True)
    return Overview(origin, width, int(fine["n"].sum()), time_us, value[keep])
