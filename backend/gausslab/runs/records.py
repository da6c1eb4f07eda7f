"""Time records at scale: batch ingestion, decimated fetch, CSV export, file import.

- :func:`write_samples` stores readings in bulk inside the caller's transaction
  (PostgreSQL ``COPY``, executemany elsewhere).
- :func:`decimated_record` fetches a run's record for display: per channel at most
  ``max_points`` points, each time bucket keeping its first, lowest, highest and last
  reading (M4), computed in SQL on PostgreSQL.
- :func:`record_csv` streams the whole record as CSV; :func:`import_coil_constant_run`
  reads such a file back, or IAGA-2002 magnetometer files and separate instrument logs
  merged by timestamp (SCIENCE.md §5), and creates an acquired run ready to solve.

Accepted import files
---------------------
**CSV** (comma, semicolon or tab separated; ``#`` lines and blank lines are skipped):
one header line, then one line per reading time. Columns, in any order:

``time`` (required)
    ISO 8601 date and time with a UTC offset, e.g. ``2026-12-13T10:00:00.25Z`` or
    ``2026-12-13 11:00:00.250+01:00`` (stored as UTC); strictly increasing.
a channel column (at least one), see :data:`CHANNELS`
    a number; an empty cell is a missing reading.
``step`` (optional)
    read and ignored: steps are derived again from the measured current.

**IAGA-2002** (the INTERMAGNET exchange format): header records (`` Format  IAGA-2002
...|``), optional comment records, the ``DATE TIME DOY`` column header and data records
``YYYY-MM-DD hh:mm:ss.sss DOY v1 v2 v3 v4`` in UTC. The element letter ending each
column name selects the channel (F, the scalar total field of e.g. a GSM-19 →
``field_nt``); 99999 (missing) and 88888 (not recorded) are missing readings.

Several files are merged by timestamp onto the time base of the one with the total
field (the magnetometer log): each other channel takes its nearest reading within
``max_gap_s`` (:func:`gausslab.science.timerecords.merge_records`); readings with no
partner are left out and counted in the run's import report.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from typing import NamedTuple

import numpy as np
from sqlalchemy import func, insert, select, text
from sqlalchemy.orm import Session

from gausslab.audit import service as audit
from gausslab.auth.models import User
from gausslab.db import session_factory
from gausslab.errors import Invalid, NotFound
from gausslab.lab import service as lab_service
from gausslab.lab.models import CoilSystem
from gausslab.runs import rollups
from gausslab.runs.models import Procedure, Run, RunState, RunStep, Sample, StepStatus
from gausslab.runs.schemas import RecordImportForm
from gausslab.runs.service import instruments_calibrated_during
from gausslab.science.timerecords import detect_current_steps, merge_records

EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
ONE_US = timedelta(microseconds=1)
IMPORT_STATION = "import"
MAX_IMPORT_BYTES = 256 * 1024 * 1024
MAX_POINTS_LIMIT = 100_000

#: Channels a time record may hold (CSV column names; IAGA-2002 elements map onto them).
CHANNELS: dict[str, str] = {
    "field_nt": "total field F of a scalar magnetometer (e.g. GSM-19), nT",
    "current_a": "coil current, A",
    "voltage_v": "voltage over the current shunt, V (current_a = voltage_v / shunt_ohm)",
    "quality": "magnetometer quality number 0..99 (GSM-19: two digits XY)",
    "x_nt": "north component X, nT",
    "y_nt": "east component Y, nT",
    "z_nt": "vertical component Z, nT",
    "h_nt": "horizontal intensity H, nT",
    "e_nt": "east component E, nT",
    "g_nt": "ΔF = F(vector) − F(scalar), nT",
    "d_arcmin": "declination D, minutes of arc",
    "i_arcmin": "inclination I, minutes of arc",
}
IAGA_ELEMENTS = {"F": "field_nt", "X": "x_nt", "Y": "y_nt", "Z": "z_nt", "H": "h_nt",
                 "E": "e_nt", "G": "g_nt", "D": "d_arcmin", "I": "i_arcmin"}
IAGA_MISSING = (99999.0, 88888.0)
# Export column order: the usual channels first, then any other alphabetically.
_ORDER = {name: i for i, name in enumerate(CHANNELS)}


def _utc(t: datetime) -> datetime:
    return t.astimezone(UTC)


def _us(t: datetime) -> int:
    """Microseconds since 1970-01-01 UTC (exact)."""
    return (t - EPOCH) // ONE_US


def _from_us(us: int) -> datetime:
    return EPOCH + timedelta(microseconds=int(us))


# --- ingestion ---------------------------------------------------------------------------


class SampleRow(NamedTuple):
    """One reading to store: ``time`` UTC-aware, ``value`` finite, ``step`` the step index."""

    time: datetime
    channel: str
    value: float
    step: int | None = None


_COPY_SQL = "COPY samples (run_id, time, channel, value, step) FROM STDIN (FORMAT BINARY)"
_COPY_TYPES = ["int4", "timestamptz", "varchar", "float8", "int4"]


def _bad_row(index: int, row) -> ValueError:
    time, channel, value = row[0], row[1], row[2]
    if not isinstance(time, datetime) or time.tzinfo is None:
        return ValueError(f"row {index}: time {time!r} is not a UTC-aware datetime")
    if not isinstance(channel, str) or not 0 < len(channel) <= 40:
        return ValueError(f"row {index}: channel {channel!r} must be a name of 1..40 characters")
    return ValueError(f"row {index}: value {value!r} of channel {channel!r} is not a finite "
                      "number")


def write_samples(session: Session, run_id: int, rows: Iterable[SampleRow]) -> int:
    """Store readings of run ``run_id`` in bulk, in the caller's transaction (not committed).

    On PostgreSQL the rows go through one binary ``COPY`` on the session's connection
    (after a flush, so a run added in the same session exists); elsewhere through one
    executemany. ``rows`` may be any iterable (a generator is streamed, not listed).
    Samples are immutable once stored. Returns the number of rows written.

    Raises ``ValueError`` naming the first bad row (naive time, non-finite value, channel
    name not of 1..40 characters); none of the batch is stored then, and on PostgreSQL
    the transaction is aborted: the caller rolls back.
    """
    session.flush()
    connection = session.connection()
    if connection.dialect.name == "postgresql":
        return _copy_samples(connection.connection.driver_connection, run_id, rows)
    rows = list(rows)
    for i, row in enumerate(rows):
        if not (isinstance(row[0], datetime) and row[0].tzinfo is not None
                and isinstance(row[1], str) and 0 < len(row[1]) <= 40
                and isinstance(row[2], int | float) and math.isfinite(row[2])):
            raise _bad_row(i, row)
    if rows:
        session.execute(insert(Sample), [
            {"run_id": run_id, "time": t, "channel": c, "value": float(v), "step": s}
            for t, c, v, s in rows
        ])
    return len(rows)


def _copy_samples(driver_connection, run_id: int, rows: Iterable[SampleRow]) -> int:
    isfinite = math.isfinite
    count = 0
    with driver_connection.cursor() as cursor:
        try:
            with cursor.copy(_COPY_SQL) as copy:
                copy.set_types(_COPY_TYPES)
                write = copy.write_row
                for time, channel, value, step in rows:
                    if time.tzinfo is None or not isfinite(value) or not 0 < len(channel) <= 40:
                        raise _bad_row(count, (time, channel, value))
                    write((run_id, time, channel, value, step))
                    count += 1
        except (AttributeError, TypeError) as exc:  # e.g. a time that is not a datetime
            raise ValueError(f"row {count}: cannot be stored as a sample ({exc})") from exc
    return count


# --- channels and the decimated record ---------------------------------------------------


def run_channels(session: Session, run_id: int) -> list[str]:
    """The channels a run has samples in, in export order (loose index scan)."""
    query = text(
        """
        WITH RECURSIVE ch(channel) AS (
            SELECT min(channel) FROM samples WHERE run_id = :run_id
            UNION ALL
            SELECT (SELECT min(s.channel) FROM samples s
                    WHERE s.run_id = :run_id AND s.channel > ch.channel)
            FROM ch WHERE ch.channel IS NOT NULL
        )
        SELECT channel FROM ch WHERE channel IS NOT NULL
        """
    )
    names = session.scalars(query, {"run_id": run_id}).all()
    return sorted(names, key=lambda name: (_ORDER.get(name, len(_ORDER)), name))


@dataclass(frozen=True)
class ChannelRecord:
    """One channel of a (possibly decimated) record.

    ``time`` and ``value`` are the points to draw, in time order, each a stored sample;
    ``n_samples`` is the number of stored samples in the requested range; ``decimated``
    says whether samples were left out (then each time bucket kept its first, lowest,
    highest and last sample).
    """

    channel: str
    time: list[datetime]
    value: list[float]
    n_samples: int
    decimated: bool


@dataclass(frozen=True)
class DecimatedRecord:
    run_id: int
    start: datetime | None  # the range the buckets divide (None: no samples)
    end: datetime | None
    max_points: int
    buckets: int  # equal time buckets between start and end, the same for every channel
    bucket_width_us: int  # bucket k holds start + k·width <= t < start + (k+1)·width
    channels: list[ChannelRecord]


# Each bucket is cut into this many sub-buckets: one pass of plain aggregates per
# sub-bucket finds each bucket's extremes and the sub-bucket holding them, and an index
# probe into that sub-bucket finds the sample (PostgreSQL has no arg-min aggregate).
SUB_BUCKETS = 8

# The per-sub-bucket aggregate, in two forms. Joined to the series of sub-bucket starts
# the planner knows how few groups there are and aggregates in parallel workers (about a
# quarter faster); but when the statistics do not know the run yet (just imported, being
# acquired) that form is planned badly, so the plain GROUP BY is used then.
_SUB_PARALLEL = """
        SELECT s.channel, g.sb, count(*) AS n, min(s.value) AS lo, max(s.value) AS hi
        FROM generate_series(CAST(:origin AS timestamptz), CAST(:end AS timestamptz),
                             :sub_us * interval '1 microsecond') AS g(sb)
        JOIN samples s ON date_bin(:sub_us * interval '1 microsecond', s.time,
                                   CAST(:origin AS timestamptz)) = g.sb
        WHERE s.run_id = :run_id AND s.channel = ANY(:channels)
          AND s.time >= :origin AND s.time <= :end
        GROUP BY s.channel, g.sb
"""
_SUB_PLAIN = """
        SELECT channel, date_bin(:sub_us * interval '1 microsecond', time,
                                 CAST(:origin AS timestamptz)) AS sb,
               count(*) AS n, min(value) AS lo, max(value) AS hi
        FROM samples
        WHERE run_id = :run_id AND channel = ANY(:channels)
          AND time >= :origin AND time <= :end
        GROUP BY channel, sb
"""
_RANGE_ESTIMATE_SQL = text(
    "EXPLAIN (FORMAT JSON) SELECT 1 FROM samples WHERE run_id = :run_id "
    "AND channel = ANY(:channels) AND time >= :origin AND time <= :end"
)
# Planned rows from which the statistics evidently know the run.
PARALLEL_FROM_ROWS = 100_000

_M4_TEMPLATE = """
    WITH sub AS MATERIALIZED ({sub}    ), bucket AS (
        SELECT channel, date_bin(:width_us * interval '1 microsecond', sb,
                                 CAST(:origin AS timestamptz)) AS b, sb, n, lo, hi
        FROM sub
    ), forward AS (
        -- Per bucket: the earliest sub-bucket holding its lowest, and its highest, value;
        -- its first sub-bucket (for its first sample).
        (SELECT DISTINCT ON (channel, b) channel, sb, lo AS v
         FROM bucket ORDER BY channel, b, lo, sb)
        UNION ALL
        (SELECT DISTINCT ON (channel, b) channel, sb, hi
         FROM bucket ORDER BY channel, b, hi DESC, sb)
        UNION ALL
        SELECT channel, min(sb), NULL FROM bucket GROUP BY channel, b
    ), backward AS (  -- its last sub-bucket (for its last sample)
        SELECT channel, max(sb) AS sb FROM bucket GROUP BY channel, b
    )
    -- Each point: an index probe into one sub-bucket (LIMIT 1: a probe whatever the
    -- statistics say).
    SELECT f.channel, p.time, p.value, NULL::numeric AS n
    FROM forward f CROSS JOIN LATERAL (
        SELECT s.time, s.value FROM samples s
        WHERE s.run_id = :run_id AND s.channel = f.channel AND s.time >= f.sb
          AND s.time < f.sb + :sub_us * interval '1 microsecond' AND s.time <= :end
          AND (f.v IS NULL OR s.value = f.v)
        ORDER BY s.time LIMIT 1
    ) p
    UNION ALL
    SELECT k.channel, p.time, p.value, NULL
    FROM backward k CROSS JOIN LATERAL (
        SELECT s.time, s.value FROM samples s
        WHERE s.run_id = :run_id AND s.channel = k.channel AND s.time >= k.sb
          AND s.time < k.sb + :sub_us * interval '1 microsecond' AND s.time <= :end
        ORDER BY s.time DESC LIMIT 1
    ) p
    UNION ALL
    SELECT channel, NULL, NULL, sum(n) FROM sub GROUP BY channel
"""
_M4_SQL = {parallel: text(_M4_TEMPLATE.format(sub=sub))
           for parallel, sub in ((True, _SUB_PARALLEL), (False, _SUB_PLAIN))}


def _m4_python(time_us: np.ndarray, values: np.ndarray, *, origin_us: int,
               width_us: int) -> np.ndarray:
    """Indices of the samples M4 keeps (samples in time order): per bucket the first,
    the earliest at the minimum, the earliest at the maximum and the last."""
    k = (time_us - origin_us) // width_us
    start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    stop = np.r_[start[1:], len(k)]
    lo = np.minimum.reduceat(values, start)
    hi = np.maximum.reduceat(values, start)
    segment = np.repeat(np.arange(len(start)), stop - start)
    at_lo = np.flatnonzero(values == lo[segment])
    at_hi = np.flatnonzero(values == hi[segment])
    i_lo = at_lo[np.searchsorted(at_lo, start)]
    i_hi = at_hi[np.searchsorted(at_hi, start)]
    return np.unique(np.concatenate([start, i_lo, i_hi, stop - 1]))


def _bucket_width_us(span_us: int, buckets: int) -> int:
    """Bucket width in µs, a multiple of SUB_BUCKETS, so that ``buckets`` cover the span."""
    sub = span_us // (buckets * SUB_BUCKETS) + 1
    return sub * SUB_BUCKETS


def decimated_record(
    session: Session,
    run_id: int,
    *,
    channels: Sequence[str] | None = None,
    start: datetime | None = None,
    end: datetime | None = None,
    max_points: int = 5000,
    in_database: bool | None = None,
) -> DecimatedRecord:
    """A run's time record for display, at most ``max_points`` points per channel.

    A channel with at most ``max_points`` samples in [start, end] comes whole. Otherwise
    the range is cut into ``max_points // 4`` equal time buckets (the same for every
    channel) and each bucket keeps four samples (M4): its first, its lowest, its highest
    and its last (the earliest one where several share the extreme value), so every
    spike and the envelope survive. ``start``/``end`` default to the first/last sample
    of the requested channels; ``channels`` to all the run's channels.

    ``in_database``: bucket in SQL (PostgreSQL; its default) or in numpy after fetching
    the range (the portable path, the default elsewhere); both give the same points
    (except which one is kept where a channel has several samples at one instant).
    """
    if session.get(Run, run_id) is None:
        raise NotFound(f"run {run_id} does not exist")
    if not 4 <= max_points <= MAX_POINTS_LIMIT:
        raise Invalid(f"max_points must lie in 4..{MAX_POINTS_LIMIT}, got {max_points}")
    for name, t in (("start", start), ("end", end)):
        if t is not None and t.tzinfo is None:
            raise Invalid(f"{name}: {t.isoformat()} has no UTC offset; add Z for UTC")
    if start is not None and end is not None and end < start:
        raise Invalid(f"end ({end.isoformat()}) is before start ({start.isoformat()})")
    names = list(dict.fromkeys(channels)) if channels else run_channels(session, run_id)
    if in_database is None:
        in_database = session.get_bind().dialect.name == "postgresql"
    buckets = max_points // 4

    # The range: as given, or the first/last sample (index lookups, per channel).
    lo, hi = start, end
    if lo is None or hi is None:
        bounds = [session.execute(
            select(func.min(Sample.time), func.max(Sample.time))
            .where(Sample.run_id == run_id, Sample.channel == name)).one() for name in names]
        firsts = [_utc(a) for a, _ in bounds if a is not None]
        lasts = [_utc(b) for _, b in bounds if b is not None]
        lo = lo if lo is not None else (min(firsts) if firsts else None)
        hi = hi if hi is not None else (max(lasts) if lasts else None)
    if lo is None or hi is None:  # no samples at all
        return DecimatedRecord(run_id, None, None, max_points, buckets, 0,
                               [ChannelRecord(n, [], [], 0, False) for n in names])
    lo, hi = _utc(lo), _utc(hi)
    width_us = _bucket_width_us(max(_us(hi) - _us(lo), 0), buckets)

    def in_range(query):
        return query.where(Sample.run_id == run_id, Sample.time >= lo, Sample.time <= hi)

    result: dict[str, ChannelRecord] = {}
    to_decimate: list[str] = []
    for name in names:
        # Counting at most max_points + 1 index entries says whether to decimate.
        probe = in_range(select(Sample.time)).where(Sample.channel == name).limit(max_points + 1)
        if session.scalar(select(func.count()).select_from(probe.subquery())) > max_points:
            to_decimate.append(name)
            continue
        rows = session.execute(
            in_range(select(Sample.time, Sample.value)).where(Sample.channel == name)
            .order_by(Sample.time, Sample.id)).all()
        result[name] = ChannelRecord(name, [_utc(t) for t, _ in rows], [v for _, v in rows],
                                     len(rows), False)
    summaries = ({name: rollups.overview(session, run_id, name, lo_us=_us(lo), hi_us=_us(hi),
                                         buckets=buckets) for name in to_decimate}
                 if to_decimate and start is None and end is None else {})
    if summaries and all(summaries.values()):
        # The whole of a complete record: M4 of its stored rollups (the same points, from
        # ~10⁴ rows instead of every sample), on the rollups' bucket grid.
        for name, summary in summaries.items():
            result[name] = ChannelRecord(name, [_from_us(int(t)) for t in summary.time_us],
                                         summary.value.tolist(), summary.n_samples, True)
        some = next(iter(summaries.values()))
        lo, width_us = _from_us(some.origin_us), some.width_us
        buckets = -(-(_us(hi) - some.origin_us + 1) // width_us)
    elif to_decimate and in_database:
        result |= _m4_in_database(session, run_id, to_decimate, lo, hi, width_us)
    elif to_decimate:
        for name in to_decimate:
            rows = session.execute(
                in_range(select(Sample.time, Sample.value)).where(Sample.channel == name)
                .order_by(Sample.time, Sample.id)).all()
            time_us = np.array([_us(t) for t, _ in rows], dtype=np.int64)
            values = np.array([v for _, v in rows], dtype=float)
            keep = _m4_python(time_us, values, origin_us=_us(lo), width_us=width_us)
            result[name] = ChannelRecord(name, [_utc(rows[i][0]) for i in keep.tolist()],
                                         values[keep].tolist(), len(rows), True)
    return DecimatedRecord(run_id, lo, hi, max_points, buckets, width_us,
                           [result[n] for n in names])


def _m4_in_database(session: Session, run_id: int, names: list[str], lo: datetime,
                    hi: datetime, width_us: int) -> dict[str, ChannelRecord]:
    # Hash aggregation whatever the statistics say (the samples of a run being acquired or
    # just imported are not analysed yet, and a sort of 10⁶ rows would spill to disk), and
    # no JIT compilation for a query that runs once; both restored afterwards.
    old = session.execute(text(
        "SELECT current_setting('enable_sort'), current_setting('jit'), "
        "set_config('enable_sort', 'off', true), set_config('jit', 'off', true)")).one()
    params = {"run_id": run_id, "channels": names, "origin": lo, "end": hi,
              "width_us": width_us, "sub_us": width_us // SUB_BUCKETS}
    (plan,) = session.execute(_RANGE_ESTIMATE_SQL, params).scalar()
    parallel = plan["Plan"]["Plan Rows"] >= PARALLEL_FROM_ROWS
    rows = session.execute(_M4_SQL[parallel], params).all()
    # (After an error the transaction is rolled back, which restores them as well.)
    session.execute(text("SELECT set_config('enable_sort', :sort, true), "
                         "set_config('jit', :jit, true)"), {"sort": old[0], "jit": old[1]})
    points: dict[str, set[tuple[datetime, float]]] = {n: set() for n in names}
    count = dict.fromkeys(names, 0)
    for channel, time, value, n in rows:
        if time is None:
            count[channel] = int(n)
        else:
            points[channel].add((time, value))
    result = {}
    for name in names:
        ordered = sorted(points[name])
        result[name] = ChannelRecord(name, [t.astimezone(UTC) for t, _ in ordered],
                                     [v for _, v in ordered], count[name], True)
    return result


# --- CSV export --------------------------------------------------------------------------


def format_time(t: datetime) -> str:
    """ISO 8601 UTC with microseconds and Z, as the export writes and the import reads."""
    return _utc(t).replace(tzinfo=None).isoformat(timespec="microseconds") + "Z"


def record_csv(session: Session, run_id: int, *, chunk_rows: int = 5000) -> Iterator[str]:
    """The whole record of a run as CSV text chunks: ``time,<channels…>,step``.

    One line per reading time (channels read at the same instant share a line; an empty
    cell is a channel not read then); times ISO 8601 UTC; values written exactly
    (shortest round-trip form), so importing the file gives the same samples back.
    """
    names = run_channels(session, run_id)
    column = {name: i for i, name in enumerate(names)}
    yield ",".join(["time", *names, "step"]) + "\n"
    rows = session.execute(
        select(Sample.time, Sample.channel, Sample.value, Sample.step)
        .where(Sample.run_id == run_id).order_by(Sample.time, Sample.channel, Sample.id)
        .execution_options(yield_per=chunk_rows))
    lines: list[str] = []
    current_time, cells, step = None, None, None

    def line() -> str:
        return (f"{format_time(current_time)},{','.join(cells)},"
                f"{'' if step is None else step}\n")

    for time, channel, value, sample_step in rows:
        i = column[channel]
        if time != current_time or cells[i]:  # a new instant (or a repeated channel)
            if cells is not None:
                lines.append(line())
                if len(lines) >= chunk_rows:
                    yield "".join(lines)
                    lines = []
            current_time, cells, step = time, [""] * len(names), None
        cells[i] = repr(float(value))
        step = sample_step if step is None else step
    if cells is not None:
        lines.append(line())
    if lines:
        yield "".join(lines)


def stream_record_csv(run_id: int) -> Iterator[str]:
    """:func:`record_csv` in a session of its own (for a streamed HTTP response)."""
    with session_factory()() as session:
        yield from record_csv(session, run_id)


#: the IAGA-2002 element of each channel it can carry, in the column order of the format
IAGA_COLUMNS = (("X", "x_nt"), ("Y", "y_nt"), ("Z", "z_nt"), ("F", "field_nt"))
IAGA_CODE = "GLB"  # no observatory code: Gausslab's own


def _iaga_header(label: str, value: str) -> str:
    return f" {label:<23}{value:<45}|\n"  # 70 columns, the last one "|"


def record_iaga2002(session: Session, run_id: int, *, station: str,
                    chunk_rows: int = 5000) -> Iterator[str]:
    """The run's magnetometer record (total field F, and X, Y, Z when it has them) as
    IAGA-2002 text chunks: 70-column header records, then one data record per reading,
    99999.00 where an element was not read at that instant. Readings are at full
    precision to 0.01 nT, as the format's F9.2 allows; :func:`parse_iaga2002` reads it back.
    """
    present = set(run_channels(session, run_id))
    elements = [(e, c) for e, c in IAGA_COLUMNS if c in present]
    if not any(c == "field_nt" for _, c in elements):
        raise ValueError(f"run {run_id} has no magnetometer record (field_nt) to export")
    yield "".join([
        _iaga_header("Format", "IAGA-2002"),
        _iaga_header("Source of Data", "Gausslab"),
        _iaga_header("Station Name", station[:45]),
        _iaga_header("IAGA Code", IAGA_CODE),
        _iaga_header("Geodetic Latitude", "999.000"),
        _iaga_header("Geodetic Longitude", "999.000"),
        _iaga_header("Elevation", "9999"),
        _iaga_header("Reported", "".join(e for e, _ in elements).ljust(4, "N")),
        _iaga_header("Sensor Orientation", "".join(e for e, _ in elements)),
        _iaga_header("Digital Sampling", "as recorded"),
        _iaga_header("Data Interval Type", "as recorded (not filtered)"),
        _iaga_header("Data Type", "variation"),
        _iaga_header("# Gausslab run", str(run_id)),
        ("DATE       TIME         DOY     "
         + "".join(f"{IAGA_CODE}{e}      " for e, _ in elements)).rstrip().ljust(69) + "|\n",
    ])
    column = {c: i for i, (_, c) in enumerate(elements)}
    rows = session.execute(
        select(Sample.time, Sample.channel, Sample.value)
        .where(Sample.run_id == run_id, Sample.channel.in_(list(column)))
        .order_by(Sample.time, Sample.channel, Sample.id).execution_options(yield_per=chunk_rows))
    lines: list[str] = []
    current_time, cells = None, None

    def line() -> str:
        t = current_time.astimezone(UTC)
        stamp = t.strftime("%Y-%m-%d %H:%M:%S.") + f"{t.microsecond // 1000:03d}"
        return (f"{stamp} {t.timetuple().tm_yday:03d}   "
                + " ".join(f"{v:9.2f}" for v in cells) + "\n")

    for time, channel, value in rows:
        i = column[channel]
        if time != current_time or cells[i] != 99999.0:
            if cells is not None:
                lines.append(line())
                if len(lines) >= chunk_rows:
                    yield "".join(lines)
                    lines = []
            current_time, cells = time, [99999.0] * len(elements)
        cells[i] = float(value)
    if cells is not None:
        lines.append(line())
    if lines:
        yield "".join(lines)


def stream_record_iaga2002(run_id: int, *, station: str) -> Iterator[str]:
    with session_factory()() as session:
        yield from record_iaga2002(session, run_id, station=station)


# --- parsing imported files --------------------------------------------------------------


@dataclass
class TimeRecord:
    """One parsed file: readings per channel on the file's own time base.

    ``time_us``: int64 microseconds since 1970-01-01 UTC, strictly increasing;
    ``channels``: float arrays of the same length, NaN where a reading is missing;
    ``line``: the file's line number of each reading (for messages).
    """

    name: str
    format: str
    time_us: np.ndarray
    channels: dict[str, np.ndarray]
    line: np.ndarray
    missing: dict[str, int] = field(default_factory=dict)
    ignored_columns: list[str] = field(default_factory=list)
    header: dict[str, str] = field(default_factory=dict)


def _check_increasing(name: str, time_us: np.ndarray, line: np.ndarray) -> None:
    bad = np.flatnonzero(np.diff(time_us) <= 0)
    if len(bad):
        i = int(bad[0]) + 1
        raise ValueError(f"{name}, line {line[i]}: time {format_time(_from_us(time_us[i]))} is "
                         f"not after the time of line {line[i - 1]} "
                         f"({format_time(_from_us(time_us[i - 1]))}); times must increase")


def _decode(name: str, data: bytes) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ValueError(f"{name}, line {line}: not UTF-8 text ({exc.reason})") from None


def _parse_time(name: str, number: int, cell: str) -> int:
    try:
        t = datetime.fromisoformat(cell)
    except ValueError:
        raise ValueError(f"{name}, line {number}: time {cell!r} is not an ISO 8601 date and "
                         "time (e.g. 2026-12-13T10:00:00Z)") from None
    if t.tzinfo is None:
        raise ValueError(f"{name}, line {number}: time {cell!r} has no UTC offset; write it "
                         "as UTC with a Z (e.g. 2026-12-13T10:00:00Z) or with its offset")
    return (t - EPOCH) // ONE_US


def parse_csv(text_: str, *, name: str) -> TimeRecord:
    """Parse a CSV time record (see the module docstring for the columns)."""
    lines = text_.splitlines()
    number, header_line = 0, None
    for number, raw in enumerate(lines, 1):
        if raw.strip() and not raw.lstrip().startswith("#"):
            header_line = raw
            break
    if header_line is None:
        raise ValueError(f"{name}: the file is empty (no header line)")
    header_number = number
    delimiter = next((d for d in (",", ";", "\t") if d in header_line), ",")
    columns = [c.strip().strip('"').strip().lower() for c in header_line.split(delimiter)]
    if "time" not in columns:
        raise ValueError(f"{name}, line {header_number}: the header has no 'time' column "
                         f"(found: {', '.join(repr(c) for c in columns)})")
    seen: set[str] = set()
    for c in columns:
        if c in seen:
            raise ValueError(f"{name}, line {header_number}: column {c!r} appears twice")
        seen.add(c)
        if c not in CHANNELS and c not in ("time", "step"):
            raise ValueError(
                f"{name}, line {header_number}: unknown column {c!r}; accepted: time, step, "
                + ", ".join(CHANNELS))
    channel_columns = [(i, c) for i, c in enumerate(columns) if c in CHANNELS]
    if not channel_columns:
        raise ValueError(f"{name}, line {header_number}: no channel column besides time "
                         f"(accepted: {', '.join(CHANNELS)})")
    time_column = columns.index("time")
    width = len(columns)
    times: list[int] = []
    numbers: list[int] = []
    values: dict[str, list[float]] = {c: [] for _, c in channel_columns}
    nan = math.nan
    for number, raw in enumerate(lines[header_number:], header_number + 1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        cells = raw.split(delimiter)
        if len(cells) != width:
            raise ValueError(f"{name}, line {number}: {len(cells)} fields, but the header has "
                             f"{width} ({delimiter.join(columns)})")
        times.append(_parse_time(name, number, cells[time_column].strip().strip('"')))
        numbers.append(number)
        for i, c in channel_columns:
            cell = cells[i].strip().strip('"')
            if not cell:
                values[c].append(nan)
                continue
            try:
                v = float(cell)
            except ValueError:
                hint = " (use a decimal point, not a comma)" if "," in cell else ""
                raise ValueError(f"{name}, line {number}, column {c}: {cell!r} is not a "
                                 f"number{hint}") from None
            if not math.isfinite(v):
                raise ValueError(f"{name}, line {number}, column {c}: {cell!r} is not a finite "
                                 "number; leave the cell empty for a missing reading")
            if c == "quality" and not (0 <= v <= 99 and v == int(v)):
                raise ValueError(f"{name}, line {number}, column quality: {cell!r} is not a "
                                 "quality number 0..99")
            values[c].append(v)
    if not times:
        raise ValueError(f"{name}: no data lines after the header (line {header_number})")
    for c, v in values.items():
        if all(math.isnan(x) for x in v):
            raise ValueError(f"{name}: column {c} has no readings (every cell is empty)")
    record = TimeRecord(
        name=name, format="csv", time_us=np.array(times, dtype=np.int64),
        channels={c: np.array(v) for c, v in values.items()},
        line=np.array(numbers), ignored_columns=["step"] if "step" in columns else [],
    )
    _check_increasing(name, record.time_us, record.line)
    record.missing = {c: int(np.isnan(v).sum()) for c, v in record.channels.items()}
    return record


def is_iaga2002(text_: str) -> bool:
    head = text_.lstrip("\ufeff").splitlines()[:1]
    return bool(head) and head[0].split()[:2] == ["Format", "IAGA-2002"]


def parse_iaga2002(text_: str, *, name: str) -> TimeRecord:
    """Parse an IAGA-2002 file (see the module docstring)."""
    lines = text_.splitlines()
    header: dict[str, str] = {}
    columns: list[str] | None = None
    number = 0
    for number, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        if raw.startswith("DATE"):
            columns = raw.replace("|", " ").split()
            break
        if not raw.rstrip().endswith("|"):
            raise ValueError(f"{name}, line {number}: a header record must end with '|' "
                             "(or the DATE TIME DOY column header is missing)")
        body = raw.rstrip()[:-1]
        if body.lstrip().startswith("#"):
            continue  # comment record
        key, value = body[:24].strip(), body[24:].strip()
        if not key:
            raise ValueError(f"{name}, line {number}: header record without a label")
        header[key] = value
    if header.get("Format", "").upper() != "IAGA-2002":
        raise ValueError(f"{name}, line 1: not an IAGA-2002 file (the Format header record "
                         f"says {header.get('Format', 'nothing')!r})")
    if columns is None:
        raise ValueError(f"{name}: no 'DATE TIME DOY …' column header line")
    header_number = number
    if columns[:3] != ["DATE", "TIME", "DOY"] or not 1 <= len(columns) - 3 <= 4:
        raise ValueError(f"{name}, line {header_number}: the column header must be DATE TIME "
                         f"DOY and 1 to 4 element columns, got {' '.join(columns)}")
    channel_of: list[str] = []
    for column in columns[3:]:
        element = column[-1].upper()
        if element not in IAGA_ELEMENTS:
            raise ValueError(f"{name}, line {header_number}: column {column!r}: element "
                             f"{element!r} is not one of {' '.join(IAGA_ELEMENTS)}")
        if IAGA_ELEMENTS[element] in channel_of:
            raise ValueError(f"{name}, line {header_number}: element {element} appears twice")
        channel_of.append(IAGA_ELEMENTS[element])
    width = len(columns)
    times: list[int] = []
    numbers: list[int] = []
    values: list[list[float]] = [[] for _ in channel_of]
    nan = math.nan
    for number, raw in enumerate(lines[header_number:], header_number + 1):
        if not raw.strip():
            continue
        cells = raw.split()
        if len(cells) != width:
            raise ValueError(f"{name}, line {number}: {len(cells)} fields, expected {width} "
                             f"({' '.join(columns)})")
        t = _parse_time(name, number, f"{cells[0]}T{cells[1]}+00:00")
        try:
            doy = int(cells[2])
        except ValueError:
            raise ValueError(f"{name}, line {number}: DOY {cells[2]!r} is not a day of the "
                             "year") from None
        expected = _from_us(t).timetuple().tm_yday
        if doy != expected:
            raise ValueError(f"{name}, line {number}: DOY {doy} does not match the date "
                             f"{cells[0]} (day {expected})")
        times.append(t)
        numbers.append(number)
        for j, cell in enumerate(cells[3:]):
            try:
                v = float(cell)
            except ValueError:
                raise ValueError(f"{name}, line {number}, column {columns[3 + j]}: {cell!r} "
                                 "is not a number") from None
            if not math.isfinite(v):
                raise ValueError(f"{name}, line {number}, column {columns[3 + j]}: {cell!r} is "
                                 "not a finite number (missing values are 99999)")
            values[j].append(nan if v in IAGA_MISSING else v)
    if not times:
        raise ValueError(f"{name}: no data records after the column header "
                         f"(line {header_number})")
    channels = {c: np.array(v) for c, v in zip(channel_of, values)}
    missing = {c: int(np.isnan(v).sum()) for c, v in channels.items()}
    # An element the instrument did not record at all (all 88888/99999) is not a channel.
    empty = [c for c, v in channels.items() if np.all(np.isnan(v))]
    record = TimeRecord(
        name=name, format="iaga-2002", time_us=np.array(times, dtype=np.int64),
        channels={c: v for c, v in channels.items() if c not in empty},
        line=np.array(numbers), missing={c: n for c, n in missing.items() if c not in empty},
        ignored_columns=[columns[3 + channel_of.index(c)] + " (no readings)" for c in empty],
        header=header,
    )
    if not record.channels:
        raise ValueError(f"{name}: every value is missing (99999/88888)")
    _check_increasing(name, record.time_us, record.line)
    return record


def parse_record_file(name: str, data: bytes) -> TimeRecord:
    """Parse an uploaded file: IAGA-2002 when its first record says so, CSV otherwise."""
    content = _decode(name, data)
    if is_iaga2002(content):
        return parse_iaga2002(content, name=name)
    return parse_csv(content, name=name)


# --- merging logs ------------------------------------------------------------------------


@dataclass
class MergedLog:
    """All channels on one time base (the magnetometer log's), NaN where missing."""

    time_us: np.ndarray
    channels: dict[str, np.ndarray]
    report: dict


def merge_logs(records: Sequence[TimeRecord], *, max_gap_s: float) -> MergedLog:
    """Bring separately logged instruments onto the time base of the magnetometer log.

    The record with the total field (``field_nt``) is the target; every channel of the
    other records takes its nearest reading within ``max_gap_s`` (missing readings are
    skipped). A target time without a partner reading gets none (reported, not hidden).
    """
    if not records:
        raise ValueError("no file given")
    with_field = [r for r in records if "field_nt" in r.channels]
    if not with_field:
        raise ValueError("no file has the total field (a field_nt column in CSV, an F element "
                         "in IAGA-2002): "
                         + "; ".join(f"{r.name} has {', '.join(r.channels)}" for r in records))
    if len(with_field) > 1:
        raise ValueError("more than one file has the total field: "
                         + ", ".join(r.name for r in with_field))
    target = with_field[0]
    owner: dict[str, str] = {}
    for r in records:
        for c in r.channels:
            if c in owner:
                raise ValueError(f"channel {c} is in both {owner[c]} and {r.name}")
            owner[c] = r.name
    t0 = int(target.time_us[0])
    time_s = (target.time_us - t0) / 1e6
    channels = dict(target.channels)
    report: dict = {"time_base": target.name, "method": "nearest", "max_gap_s": max_gap_s,
                    "channels": {}}
    for r in records:
        if r is target:
            continue
        source_s = (r.time_us - t0) / 1e6
        for c, v in r.channels.items():
            valid = ~np.isnan(v)
            merged = merge_records(time_s=time_s, source_time_s=source_s[valid],
                                   source_values=v[valid], max_gap_s=max_gap_s)
            channels[c] = merged.values
            used = merged.gap_s[merged.matched]
            report["channels"][c] = {
                "from": r.name,
                "matched": int(merged.matched.sum()),
                "unmatched": len(merged.unmatched_index),
                "largest_gap_s": float(used.max()) if len(used) else None,
            }
            if not merged.matched.any():
                raise ValueError(
                    f"{r.name}: no reading of {c} lies within {max_gap_s} s of a reading of "
                    f"{target.name} (its times {format_time(_from_us(r.time_us[0]))} .. "
                    f"{format_time(_from_us(r.time_us[-1]))}, the magnetometer's "
                    f"{format_time(_from_us(target.time_us[0]))} .. "
                    f"{format_time(_from_us(target.time_us[-1]))}); check the clocks or "
                    "max_gap_s")
    return MergedLog(time_us=target.time_us, channels=channels, report=report)


# --- import of a coil-constant run -------------------------------------------------------


def _file_report(r: TimeRecord, data: bytes) -> dict:
    return {
        "name": r.name,
        "format": r.format,
        "sha256": hashlib.sha256(data).hexdigest(),
        "readings": len(r.time_us),
        "first": format_time(_from_us(r.time_us[0])),
        "last": format_time(_from_us(r.time_us[-1])),
        "channels": list(r.channels),
        "missing": r.missing,
        "ignored_columns": r.ignored_columns,
        **({"header": r.header} if r.header else {}),
    }


def import_coil_constant_run(
    session: Session, files: Sequence[tuple[str, bytes]], data: RecordImportForm, *,
    operator: User,
) -> Run:
    """Create an acquired coil-constant run from imported time records (not committed).

    The files are parsed and merged by timestamp; the current comes from ``current_a``
    (or ``voltage_v / shunt_ohm``); steps (zero, +I, −I …) are found by level detection
    in the measured current and stored as the run's schedule, so the run solves like an
    acquired one. Bad input raises :class:`Invalid` naming the file and line.
    """
    if data.procedure != Procedure.coil_constant:
        raise Invalid(f"procedure: only {Procedure.coil_constant.value} can be imported")
    coil_system = session.get(CoilSystem, data.coil_system_id)
    if coil_system is None:
        raise Invalid(f"coil_system_id: coil system {data.coil_system_id} does not exist")
    axis = coil_system.axis(data.axis)
    if axis is None:
        names = ", ".join(a.name for a in coil_system.axes)
        raise Invalid(f"axis: coil system {coil_system.name!r} has no axis {data.axis!r} ({names})")
    if not files:
        raise Invalid("files: give at least one time-record file")
    size = sum(len(content) for _, content in files)
    if size > MAX_IMPORT_BYTES:
        raise Invalid(f"files: {size} bytes in all, more than the {MAX_IMPORT_BYTES} accepted")
    names = [n for n, _ in files]
    if len(set(names)) != len(names):
        raise Invalid(f"files: two files have the same name ({', '.join(names)})")
    try:
        records = [parse_record_file(name, content) for name, content in files]
        merged = merge_logs(records, max_gap_s=data.max_gap_s)
    except ValueError as exc:
        raise Invalid(str(exc)) from None
    channels = merged.channels
    if "current_a" in channels:
        if data.shunt_ohm is not None and "voltage_v" in channels:
            raise Invalid("shunt_ohm: the record has a current_a column already; give either "
                          "current_a or voltage_v with shunt_ohm")
        current_source = "current_a"
    elif "voltage_v" in channels:
        if data.shunt_ohm is None:
            raise Invalid("shunt_ohm: the record has the shunt voltage (voltage_v) but no "
                          "current; give shunt_ohm to compute current_a = voltage_v / shunt_ohm")
        channels["current_a"] = channels["voltage_v"] / data.shunt_ohm
        current_source = f"voltage_v / {data.shunt_ohm} Ω"
    else:
        raise Invalid("no current in the record: give a current_a column, or voltage_v and "
                      "shunt_ohm (files: " + ", ".join(names) + ")")

    current = channels["current_a"]
    levels = [0.0, data.current_a, -data.current_a]
    tolerance = data.level_tolerance_a or 0.1 * data.current_a
    if not tolerance < data.current_a / 2:
        raise Invalid(f"level_tolerance_a: {tolerance} A must be less than half of current_a "
                      f"({data.current_a / 2} A)")
    steps = detect_current_steps(current_a=current, levels_a=levels, tolerance_a=tolerance,
                                 min_samples=data.min_step_samples)
    measured = current[~np.isnan(current)]
    found = sorted({float(x) for x in steps.level_a})
    if 0.0 not in found or len(found) < 2:
        span = (f"{measured.min():.6g} .. {measured.max():.6g} A" if len(measured)
                else "no reading")
        raise Invalid(
            f"current_a: no zero step and ±{data.current_a} A steps in the measured current "
            f"(levels found: {found or 'none'}; measured {span}; tolerance ±{tolerance:.3g} A, "
            f"at least {data.min_step_samples} readings per step)")

    time_us = merged.time_us
    n = len(time_us)
    start_us = time_us[steps.first_index]
    end_us = np.where(steps.stop_index < n, time_us[np.minimum(steps.stop_index, n - 1)],
                      time_us[-1] + 1)
    durations = (end_us - start_us) / 1e6
    # The keys of an acquired coil-constant run (its plan can be drafted again from them),
    # then what the import found.
    parameters = {
        "axis": axis.name,
        "axes": [axis.name],
        "current_a": data.current_a,
        "repetitions": int(steps.repetition.max()) + 1,
        "dwell_s": round(float(np.median(durations)), 3),
        "dead_band_s": data.dead_band_s,
        "drift_limit_nt": data.drift_limit_nt,
        "import": {
            "files": [_file_report(r, content) for r, (_, content) in zip(records, files)],
            "merge": merged.report,
            "current": current_source,
            "level_detection": {
                "levels_a": levels,
                "tolerance_a": tolerance,
                "min_samples": data.min_step_samples,
                "steps": len(steps.level_a),
                "unclassified_readings": steps.unclassified,
                "short_runs": len(steps.short_runs),
                "short_runs_first": [
                    {"time": format_time(_from_us(time_us[i])), "readings": c, "level_a": lv}
                    for i, c, lv in steps.short_runs[:50]],
            },
        },
    }
    expected = sum(int(np.count_nonzero(~np.isnan(v))) for v in channels.values())
    parameters["import"]["samples"] = expected
    times = [_from_us(t) for t in time_us.tolist()]
    instruments = instruments_calibrated_during(session, data.instrument_ids,
                                                first=times[0].date(), last=times[-1].date())
    run = Run(
        procedure=Procedure.coil_constant, state=RunState.acquired, coil_system=coil_system,
        axis=axis, operator=operator, station=IMPORT_STATION, parameters=parameters,
        progress=1.0, started_at=times[0], finished_at=times[-1], instruments=instruments,
    )
    session.add(run)
    session.flush()
    in_force = lab_service.record_certificates_in_force(session, run, on=times[0].date())
    session.add_all(
        RunStep(run_id=run.id, index=k, repetition=int(rep), commanded_current_a=float(level),
                started_at=_from_us(a), ended_at=_from_us(b), status=StepStatus.complete,
                note="detected in the imported current")
        for k, (rep, level, a, b) in enumerate(zip(steps.repetition.tolist(),
                                                   steps.level_a.tolist(), start_us.tolist(),
                                                   end_us.tolist())))
    # Every reading keeps the step whose window holds it (None outside every step).
    k = np.searchsorted(start_us, time_us, side="right") - 1
    inside = (k >= 0) & (time_us < end_us[np.maximum(k, 0)])
    sample_step = [int(s) if ok else None for s, ok in zip(k.tolist(), inside.tolist())]
    order = sorted(channels, key=lambda c: (_ORDER.get(c, len(_ORDER)), c))
    columns = [(c, channels[c].tolist()) for c in order]

    def rows() -> Iterator[SampleRow]:
        isnan = math.isnan
        for i, t in enumerate(times):
            s = sample_step[i]
            for c, values in columns:
                if not isnan(v := values[i]):
                    yield SampleRow(t, c, v, s)

    written = write_samples(session, run.id, rows())
    rollups.build(session, run.id)  # the record is complete: its overview once
    audit.record(session, actor=operator, action="import", entity=run, changes={
        "state": RunState.acquired.value, "procedure": run.procedure,
        "coil_system_id": coil_system.id, "axis": axis.name, "samples": written,
        "instrument_ids": [i.id for i in instruments], "certificate_ids": in_force,
        "steps": len(steps.level_a),
        "files": [{k: f[k] for k in ("name", "format", "sha256", "readings")}
                  for f in parameters["import"]["files"]],
        **{k: v for k, v in parameters.items() if k != "import"},
    })
    return run
