"""Time records at scale, on real PostgreSQL: COPY ingestion, M4 decimation, CSV export,
IAGA-2002 and CSV import with separate logs merged by timestamp, and the import → solve
round trip on a synthetic PTB-like record (thesis Table 13/14: X axis 46 498.16 nT/A)."""

import io
import math
import secrets
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from sqlalchemy import select

from tests.api.test_lab import coil_system_body
from tests.helpers import wait_for

T0 = datetime(2026, 12, 13, 1, 0, tzinfo=UTC)  # 01:00 UTC, a quiet hour (SCIENCE.md §5)
S_X = 46_498.16  # nT/A, PTB Braunbek X (thesis Table 14)
B_ALONG_X, B_ACROSS = 18_800.0, 45_400.0  # nT, ambient at PTB (thesis Fig. 18 table)
R_SHUNT = 1.0003175  # Ω, PTB's R1
CURRENT = 0.95  # A, thesis Table 13


# --- fixtures and helpers --------------------------------------------------------------------


@pytest.fixture(scope="module")
def system(client, auth_headers):
    body = coil_system_body(name=f"PTB-like {secrets.token_hex(3)}")
    response = client.post("/api/v1/coil-systems", json=body, headers=auth_headers)
    assert response.status_code == 201, response.text
    return response.json()


def empty_run(session) -> int:
    """A draft run with no samples (for writing samples directly)."""
    from gausslab.auth.models import User
    from gausslab.lab.models import CoilAxis, CoilSystem
    from gausslab.runs.models import Run

    operator = User(email=f"records-{secrets.token_hex(4)}@lab.example", password_hash="-",
                    role="technician")
    coil = CoilSystem(name=f"records {secrets.token_hex(4)}", kind="helmholtz", axes=[
        CoilAxis(name="X", orientation="N-S", approx_constant_nt_per_a=46_500,
                 resistance_ohm=13.3, max_current_a=1.2)])
    run = Run(procedure="coil_constant", coil_system=coil, axis=coil.axes[0],
              operator=operator, station="none",
              parameters={"dead_band_s": 3.0})
    session.add(run)
    session.commit()
    return run.id


def ptb_sequence(*, repetitions=8, dwell_s=20.0, rate_hz=1.0, seed=0, t0=T0):
    """Magnetometer times, true currents and fields of zero, +I, −I steps with settling."""
    rng = np.random.default_rng(seed)
    levels = np.r_[np.tile([0.0, CURRENT, -CURRENT], repetitions), 0.0]
    duration = len(levels) * dwell_s
    t = np.arange(0.0, duration, 1.0 / rate_hz) + 0.137

    def current(ts):
        k = np.minimum((ts // dwell_s).astype(int), len(levels) - 1)
        since = ts - k * dwell_s
        before = np.where(k > 0, levels[np.maximum(k - 1, 0)], 0.0)
        return levels[k] + (before - levels[k]) * np.exp(-since / 0.25)  # source settles

    # The ambient vector drifts slowly (a few nT an hour, both components).
    along = B_ALONG_X + 1.5 * np.sin(2 * np.pi * t / 7200.0)
    across = B_ACROSS + 2.0 * np.sin(2 * np.pi * t / 5400.0 + 1.0)
    field = np.hypot(current(t) * S_X + along, across) + rng.normal(0, 0.05, len(t))
    return {"t0": t0, "t": t, "field": field, "current": current, "levels": levels,
            "rng": rng}


def iso(t0, seconds) -> str:
    return (t0 + timedelta(seconds=float(seconds))).isoformat().replace("+00:00", "Z")


def iaga_text(t0, t, f, *, missing=()) -> str:
    """An IAGA-2002 file of a GSM-19: X, Y, Z not recorded (88888), F in nT."""
    header = [
        ("Format", "IAGA-2002"), ("Source of Data", "Gausslab test"),
        ("Station Name", "Braunschweig"), ("IAGA CODE", "PTB"),
        ("Geodetic Latitude", "52.296"), ("Geodetic Longitude", "10.459"),
        ("Elevation", "80"), ("Reported", "XYZF"), ("Sensor Orientation", "F"),
        ("Digital Sampling", "1 second"), ("Data Interval Type", "1-second (instantaneous)"),
        ("Data Type", "variation"),
    ]
    lines = [f" {k:<23}{v:<44}|" for k, v in header]
    lines.append(f" {'# GSM-19 Overhauser, total field only':<67}|")
    lines.append("DATE       TIME         DOY     PTBX      PTBY      PTBZ      PTBF   |")
    for i, (s, value) in enumerate(zip(t, f)):
        at = t0 + timedelta(seconds=float(s))
        stamp = at.strftime("%Y-%m-%d %H:%M:%S.") + f"{at.microsecond // 1000:03d}"
        value = 99999.0 if i in missing else value
        lines.append(f"{stamp} {at.timetuple().tm_yday:03d}    "
                     f"{88888.0:9.2f} {88888.0:9.2f} {88888.0:9.2f} {value:9.2f}")
    return "\n".join(lines) + "\n"


def voltmeter_csv(t0, t, v) -> str:
    lines = ["# Agilent 3458A over R1 (1 V range)", "time,voltage_v"]
    lines += [f"{iso(t0, s)},{x:.9f}" for s, x in zip(t, v)]
    return "\n".join(lines) + "\n"


def import_files(client, headers, system, files, **form):
    data = {"coil_system_id": system["id"], "axis": "X", "current_a": CURRENT} | form
    return client.post(
        "/api/v1/runs/import", headers=headers, data={k: str(v) for k, v in data.items()},
        files=[("files", (name, content.encode() if isinstance(content, str) else content,
                          "text/plain")) for name, content in files])


def stored(session, run_id):
    from gausslab.runs.models import Sample

    session.expire_all()
    rows = session.query(Sample.time, Sample.channel, Sample.value, Sample.step).filter(
        Sample.run_id == run_id).order_by(Sample.time, Sample.channel).all()
    return [(t, c, v, s) for t, c, v, s in rows]


# --- ingestion ---------------------------------------------------------------------------


def test_write_samples_copies_rows_in_the_callers_transaction(db_session):
    from gausslab.runs.records import SampleRow, write_samples

    run_id = empty_run(db_session)
    rows = [SampleRow(T0 + timedelta(seconds=i), channel, 49_000.0 + i, i // 10)
            for i in range(2000) for channel in ("field_nt", "current_a")]
    assert write_samples(db_session, run_id, rows) == 4000
    db_session.rollback()  # not committed: nothing stays
    assert stored(db_session, run_id) == []
    write_samples(db_session, run_id, iter(rows))  # any iterable
    db_session.commit()
    got = stored(db_session, run_id)
    assert len(got) == 4000
    assert got[0] == (T0, "current_a", 49_000.0, 0)
    assert all(t.tzinfo is not None for t, *_ in got)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ((datetime(2026, 12, 13), "field_nt", 1.0, None), "not a UTC-aware datetime"),
        ((T0, "field_nt", math.nan, None), "is not a finite number"),
        ((T0, "x" * 41, 1.0, None), "1..40 characters"),
    ],
)
def test_write_samples_refuses_bad_rows(db_session, bad, message):
    from gausslab.runs.records import SampleRow, write_samples

    run_id = empty_run(db_session)
    rows = [SampleRow(T0, "field_nt", 1.0), SampleRow(*bad)]
    with pytest.raises(ValueError, match=r"row 1: .*" + message.replace(".", r"\.")):
        write_samples(db_session, run_id, rows)
    db_session.rollback()
    assert stored(db_session, run_id) == []


# --- decimation --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def long_record(database):
    """30 000 readings of three channels with spikes, written by COPY."""
    return write_long_record()


def write_long_record(seed=5):
    from gausslab.db import session_factory
    from gausslab.runs.records import SampleRow, write_samples

    rng = np.random.default_rng(seed)
    n = 30_000
    t_us = np.cumsum(rng.integers(50_000, 150_000, n))  # irregular, ~10 Hz
    field = 49_000 + np.cumsum(rng.normal(0, 0.2, n))
    field[rng.choice(n, 40, replace=False)] += rng.choice([-300.0, 300.0], 40)  # spikes
    current = np.where((t_us // 20_000_000) % 3 == 1, CURRENT, 0.0) + rng.normal(0, 1e-5, n)
    quality = rng.choice([99.0, 98.0, 89.0], n, p=[0.9, 0.08, 0.02])
    channels = {"field_nt": field, "current_a": current, "quality": quality}
    times = [T0 + timedelta(microseconds=int(u)) for u in t_us]
    with session_factory()() as session:
        run_id = empty_run(session)
        write_samples(session, run_id, (
            SampleRow(t, c, float(channels[c][i]), None)
            for i, t in enumerate(times) for c in channels))
        session.commit()
    return run_id, t_us, channels


def us(text: str) -> int:
    """µs after T0 of an ISO time from the API."""
    return (datetime.fromisoformat(text) - T0) // timedelta(microseconds=1)


def check_m4(record_json, t_us, values):
    """Every bucket's first, last, min and max are among the points; no point is invented.

    ``t_us``: the stored times, µs after T0.
    """
    start_us = us(record_json["start"])
    width = record_json["bucket_width_us"]
    channel = record_json["channel"]
    got_t = np.array([us(t) for t in channel["time"]])
    got_v = np.array(channel["value"])
    assert len(got_t) <= record_json["max_points"]
    assert np.all(np.diff(got_t) >= 0)
    stored_pairs = set(zip(t_us.tolist(), values.tolist()))
    assert set(zip(got_t.tolist(), got_v.tolist())) <= stored_pairs
    k_all = (t_us - start_us) // width
    k_got = (got_t - start_us) // width
    buckets = np.unique(k_all)
    assert 0 <= buckets.min() and buckets.max() < record_json["buckets"]
    for k in buckets:
        inside, picked = values[k_all == k], got_v[k_got == k]
        assert inside.min() in picked and inside.max() in picked, f"bucket {k}"
        assert t_us[k_all == k][0] in got_t[k_got == k] and t_us[k_all == k][-1] in got_t
    return got_t, got_v


def test_decimated_record_keeps_each_buckets_min_and_max(client, auth_headers, long_record):
    run_id, t_us, channels = long_record
    response = client.get(f"/api/v1/runs/{run_id}/record", params={"max_points": 400},
                          headers=auth_headers)
    assert response.status_code == 200, response.text
    record = response.json()
    assert record["buckets"] == 100 and record["max_points"] == 400
    assert [c["channel"] for c in record["channels"]] == ["field_nt", "current_a", "quality"]
    for channel in record["channels"]:
        assert channel["decimated"] and channel["n_samples"] == len(t_us)
        assert len(channel["time"]) <= 400
        check_m4(record | {"channel": channel}, t_us, channels[channel["channel"]])
    spikes = record["channels"][0]["value"]
    assert max(spikes) == channels["field_nt"].max()  # the spikes survive
    assert min(spikes) == channels["field_nt"].min()


@pytest.mark.parametrize("parallel_from_rows", [0, 10**12])  # both forms of the aggregate
def test_sql_and_portable_decimation_agree(db_session, long_record, monkeypatch,
                                           parallel_from_rows):
    from gausslab.runs import records
    from gausslab.runs.records import decimated_record

    monkeypatch.setattr(records, "PARALLEL_FROM_ROWS", parallel_from_rows)
    run_id, t_us, _ = long_record
    start = T0 + timedelta(microseconds=int(t_us[5000]) + 3)
    end = T0 + timedelta(microseconds=int(t_us[21000]))
    kwargs = {"channels": ["field_nt", "quality"], "start": start, "end": end,
              "max_points": 1000}
    in_sql = decimated_record(db_session, run_id, in_database=True, **kwargs)
    in_numpy = decimated_record(db_session, run_id, in_database=False, **kwargs)
    assert in_sql == in_numpy
    assert in_sql.channels[0].n_samples == 21000 - 5000
    assert in_sql.channels[0].time[0] >= start and in_sql.channels[0].time[-1] == end


def test_the_overview_from_rollups_is_the_m4_of_the_raw_samples(client, auth_headers,
                                                                 database):
    from gausslab.db import session_factory
    from gausslab.runs import rollups
    from gausslab.runs.records import _m4_python

    run_id, t_us, channels = write_long_record(seed=6)
    path, params = f"/api/v1/runs/{run_id}/record", {"max_points": 400}
    raw = client.get(path, params=params, headers=auth_headers).json()
    with session_factory()() as session:
        assert rollups.build(session, run_id) <= 3 * rollups.FINE_BUCKETS
        session.commit()
    record = client.get(path, params=params, headers=auth_headers).json()
    assert record["bucket_width_us"] % (1 << 10) == 0  # whole fine buckets (2^k µs wide)
    origin = us(record["start"])
    for channel, before in zip(record["channels"], raw["channels"]):
        assert channel["decimated"] and channel["n_samples"] == before["n_samples"]
        check_m4(record | {"channel": channel}, t_us, channels[channel["channel"]])
        # exactly the points M4 over every raw sample gives on the same buckets
        keep = _m4_python(t_us, channels[channel["channel"]], origin_us=origin,
                          width_us=record["bucket_width_us"])
        assert [us(t) for t in channel["time"]] == t_us[keep].tolist()
        assert channel["value"] == channels[channel["channel"]][keep].tolist()
    # A range asked for is decimated from the raw samples (rollups cover whole records).
    ranged = client.get(path, params=params | {"start": raw["start"]}, headers=auth_headers)
    assert ranged.json() == raw


def test_short_or_zoomed_record_comes_whole(client, auth_headers, long_record):
    run_id, t_us, channels = long_record
    start, end = iso(T0, t_us[100] / 1e6), iso(T0, t_us[299] / 1e6)
    record = client.get(f"/api/v1/runs/{run_id}/record", headers=auth_headers,
                        params={"channel": "field_nt", "start": start, "end": end}).json()
    (channel,) = record["channels"]
    assert not channel["decimated"] and channel["n_samples"] == 200
    assert channel["value"] == channels["field_nt"][100:300].tolist()


def test_record_errors(client, auth_headers, long_record):
    run_id = long_record[0]
    assert client.get("/api/v1/runs/999999/record", headers=auth_headers).status_code == 404
    assert client.get("/api/v1/runs/999999/record.csv", headers=auth_headers).status_code == 404
    naive = client.get(f"/api/v1/runs/{run_id}/record", headers=auth_headers,
                       params={"start": "2026-12-13T01:00:00"})
    assert naive.status_code == 422 and "no UTC offset" in naive.json()["detail"]
    backwards = client.get(f"/api/v1/runs/{run_id}/record", headers=auth_headers,
                           params={"start": iso(T0, 10), "end": iso(T0, 5)})
    assert backwards.status_code == 422 and "before start" in backwards.json()["detail"]
    few = client.get(f"/api/v1/runs/{run_id}/record", headers=auth_headers,
                     params={"max_points": 2})
    assert few.status_code == 422 and "max_points" in few.json()["detail"]


# --- parsing and merging -----------------------------------------------------------------


def test_iaga2002_parse_with_missing_values():
    from gausslab.runs.records import parse_record_file

    t = np.arange(0.0, 10.0)
    f = 49_138.0 + np.arange(10) * 0.01
    record = parse_record_file("ptb.sec", iaga_text(T0, t, f, missing={3, 7}).encode())
    assert record.format == "iaga-2002"
    assert list(record.channels) == ["field_nt"]  # X, Y, Z all 88888: not recorded
    assert record.ignored_columns == ["PTBX (no readings)", "PTBY (no readings)",
                                      "PTBZ (no readings)"]
    assert record.missing == {"field_nt": 2}
    assert record.header["IAGA CODE"] == "PTB" and record.header["Reported"] == "XYZF"
    values = record.channels["field_nt"]
    assert np.isnan(values[[3, 7]]).all()
    np.testing.assert_allclose(np.delete(values, [3, 7]), np.delete(f, [3, 7]), atol=1e-9)
    start_us = (T0 - datetime(1970, 1, 1, tzinfo=UTC)) // timedelta(microseconds=1)
    assert record.time_us.tolist() == [start_us + int(s) * 1_000_000 for s in t]
    assert record.line.tolist() == list(range(15, 25))  # 12 header, 1 comment, DATE line


def test_csv_parse_accepts_offsets_comments_and_empty_cells():
    from gausslab.runs.records import parse_csv

    text = ("# exported by hand\n\ntime;field_nt;current_a;step\n"
            "2026-12-13T02:00:00+01:00;49000.5;;0\n"
            "2026-12-13 01:00:01.5Z;49000.25;0.95;1\n")
    record = parse_csv(text, name="log.csv")
    assert record.time_us[1] - record.time_us[0] == 1_500_000
    assert record.missing == {"field_nt": 0, "current_a": 1}
    assert record.ignored_columns == ["step"] and record.line.tolist() == [4, 5]


def test_merge_of_magnetometer_and_voltmeter_logs():
    from gausslab.runs.records import merge_logs, parse_record_file

    t_mag = np.arange(0.0, 20.0)  # 1 Hz magnetometer
    t_volt = np.arange(0.2, 15.0, 0.5)  # 2 Hz voltmeter, its own clock phase, stops early
    volts = 0.9 + t_volt * 1e-3
    mag = parse_record_file("mag.sec", iaga_text(T0, t_mag, 49_000 + t_mag).encode())
    volt = parse_record_file("volt.csv", voltmeter_csv(T0, t_volt, volts).encode())
    merged = merge_logs([volt, mag], max_gap_s=0.3)
    assert merged.report["time_base"] == "mag.sec"
    assert merged.time_us.tolist() == mag.time_us.tolist()
    v = merged.channels["voltage_v"]
    # Each magnetometer second takes the voltmeter reading 0.2 s after it (nearest).
    np.testing.assert_allclose(v[:15], 0.9 + (t_mag[:15] + 0.2) * 1e-3, rtol=1e-12)
    assert np.isnan(v[15:]).all()  # after the voltmeter log ends: reported, not invented
    assert merged.report["channels"]["voltage_v"] == {
        "from": "volt.csv", "matched": 15, "unmatched": 5,
        "largest_gap_s": pytest.approx(0.2)}


def test_detect_current_steps():
    from gausslab.science.timerecords import detect_current_steps

    seq = ([0.0] * 5 + [CURRENT] * 5 + [0.4] + [-CURRENT] * 5 + [0.0] * 4
           + [CURRENT] * 2 + [math.nan] + [CURRENT] * 3 + [0.0] * 2 + [-CURRENT] + [0.0] * 3)
    steps = detect_current_steps(current_a=np.array(seq) + 2e-5,
                                 levels_a=[0, CURRENT, -CURRENT], tolerance_a=0.095)
    assert steps.level_a.tolist() == [0, CURRENT, -CURRENT, 0, CURRENT, 0]
    assert steps.first_index.tolist() == [0, 5, 11, 16, 20, 29]
    assert steps.stop_index.tolist() == [5, 10, 16, 20, 26, 32]  # the NaN does not split
    assert steps.repetition.tolist() == [0, 0, 0, 1, 1, 1]
    # Two zero readings and a single −I reading are too short to be steps: listed.
    assert steps.short_runs == ((26, 2, 0.0), (28, 1, -CURRENT))
    assert steps.unclassified == 2 and steps.step_index[10] == -1 and steps.step_index[22] == -1
    with pytest.raises(ValueError, match="less than half"):
        detect_current_steps(current_a=seq, levels_a=[0, 1], tolerance_a=0.6)


# --- import ------------------------------------------------------------------------------


def single_csv(seq) -> str:
    """One CSV with field, current and quality (as an acquisition export has)."""
    current = seq["current"](seq["t"]) + seq["rng"].normal(0, 2e-6, len(seq["t"]))
    lines = ["time,field_nt,current_a,quality"]
    lines += [f"{iso(seq['t0'], s)},{b:.3f},{i:.7f},99"
              for s, b, i in zip(seq["t"], seq["field"], current)]
    return "\n".join(lines) + "\n"


def test_csv_export_import_round_trip(client, auth_headers, system, db_session):
    seq = ptb_sequence(repetitions=3)
    first = import_files(client, auth_headers, system, [("ptb.csv", single_csv(seq))])
    assert first.status_code == 201, first.text
    run = first.json()
    assert run["state"] == "acquired" and run["station"] == "import"
    assert run["parameters"]["repetitions"] == 3
    report = run["parameters"]["import"]
    assert report["files"][0]["readings"] == len(seq["t"])
    assert report["samples"] == 3 * len(seq["t"])
    steps = client.get(f"/api/v1/runs/{run['id']}/steps", headers=auth_headers).json()
    assert [s["commanded_current_a"] for s in steps] == seq["levels"].tolist()
    assert [s["repetition"] for s in steps] == [0, 0, 0, 1, 1, 1, 2, 2, 2, 2]
    assert all(s["status"] == "complete" for s in steps)
    from gausslab.runs import service
    from gausslab.runs.models import Run

    # Its parameters are those of an acquired run: the plan drafted from them matches.
    assert len(service.plan_of(db_session.get(Run, run["id"]))) == len(steps)

    exported = client.get(f"/api/v1/runs/{run['id']}/record.csv", headers=auth_headers)
    assert exported.status_code == 200
    assert exported.headers["content-type"].startswith("text/csv")
    text = exported.text
    assert text.splitlines()[0] == "time,field_nt,current_a,quality,step"
    assert len(text.splitlines()) == 1 + len(seq["t"])

    again = import_files(client, auth_headers, system, [("export.csv", text)])
    assert again.status_code == 201, again.text
    copy = again.json()
    assert stored(db_session, copy["id"]) == stored(db_session, run["id"])
    copy_steps = client.get(f"/api/v1/runs/{copy['id']}/steps", headers=auth_headers).json()
    assert [(s["started_at"], s["ended_at"]) for s in copy_steps] == \
        [(s["started_at"], s["ended_at"]) for s in steps]

    events = client.get("/api/v1/audit", params={"entity": "runs", "entity_id": copy["id"]},
                        headers=auth_headers).json()["items"]
    (event,) = [e for e in events if e["action"] == "import"]
    assert event["changes"]["samples"] == 3 * len(seq["t"])
    assert event["changes"]["files"][0]["name"] == "export.csv"


def good_logs():
    seq = ptb_sequence(repetitions=2)
    mag = iaga_text(T0, seq["t"], seq["field"])
    t_volt = np.arange(0.0, seq["t"][-1], 0.5)
    return seq, mag, voltmeter_csv(T0, t_volt, seq["current"](t_volt) * R_SHUNT)


@pytest.mark.parametrize(
    ("break_it", "message"),
    [
        (lambda mag, volt: (mag, volt.replace("2026-12-13T01:00:01", "13.12.2026 01:00:01", 1)),
         "volt.csv, line 5: time '13.12.2026 01:00:01"),
        (lambda mag, volt: (mag, volt.replace("2026-12-13T01:00:02Z", "2026-12-13T01:00:02", 1)),
         "volt.csv, line 7: time '2026-12-13T01:00:02' has no UTC offset"),
        (lambda mag, volt: (mag, volt.replace(",0.", ",0,", 1)),
         "volt.csv, line 3: 3 fields, but the header has 2"),
        (lambda mag, volt: (mag, volt.replace("time,voltage_v", "time,volts")),
         "volt.csv, line 2: unknown column 'volts'"),
        (lambda mag, volt: (mag, volt.replace(",0.000000000", ",zero", 1)),
         "volt.csv, line 3, column voltage_v: 'zero' is not a number"),
        (lambda mag, volt: (mag, volt.replace("2026-12-13T01:00:01Z", "2026-12-13T01:00:00Z", 1)),
         "volt.csv, line 5: time 2026-12-13T01:00:00.000000Z is not after the time of line 4"),
        (lambda mag, volt: (mag.replace(" 347 ", " 346 ", 1), volt),
         "mag.sec, line 15: DOY 346 does not match the date 2026-12-13 (day 347)"),
        (lambda mag, volt: (mag.replace(f"{'Braunschweig':<44}|", "Braunschweig"), volt),
         "mag.sec, line 3: a header record must end with '|'"),
        (lambda mag, volt: (mag.replace("PTBF", "PTBQ"), volt),
         "mag.sec, line 14: column 'PTBQ': element 'Q'"),
        (lambda mag, volt: (mag.rsplit("\n", 2)[0] + "\n2026-12-13 01:03:00.137 347 1 2\n",
                            volt),
         f"mag.sec, line {14 + 2 * 3 * 20 + 20}: 5 fields, expected 7"),
        (lambda mag, volt: (mag, volt.replace("voltage_v", "field_nt")),
         "more than one file has the total field"),
        (lambda mag, volt: (mag, volt.replace("voltage_v", "quality")),
         "is not a quality number 0..99"),
    ],
)
def test_bad_files_are_422_naming_file_and_line(client, auth_headers, system, break_it,
                                                message):
    _, mag, volt = good_logs()
    mag, volt = break_it(mag, volt)
    response = import_files(client, auth_headers, system, [("mag.sec", mag), ("volt.csv", volt)],
                            shunt_ohm=R_SHUNT)
    assert response.status_code == 422, response.text
    assert message in response.json()["detail"]


@pytest.mark.parametrize(
    ("files", "form", "message"),
    [
        ("volt", {}, "no file has the total field"),
        ("mag", {}, "no current in the record"),
        ("both", {}, "give shunt_ohm to compute current_a"),
        ("both", {"current_a": 0.5, "shunt_ohm": R_SHUNT}, "no zero step and ±0.5 A steps"),
        ("both", {"coil_system_id": 999_999}, "coil system 999999 does not exist"),
        ("both", {"axis": "W"}, "has no axis 'W'"),
        ("both", {"current_a": -1}, "current_a: Input should be greater than 0"),
        ("binary", {}, "junk.bin, line 1: not UTF-8 text"),
        ("late", {"shunt_ohm": R_SHUNT}, "no reading of voltage_v lies within 1.0 s"),
        ("empty", {"shunt_ohm": R_SHUNT}, "empty.csv: column voltage_v has no readings"),
        ("both", {"current_a": "inf"}, "current_a: Input should be a finite number"),
    ],
)
def test_bad_imports_are_422(client, auth_headers, system, files, form, message):
    _, mag, volt = good_logs()
    chosen = {
        "volt": [("volt.csv", volt)],
        "mag": [("mag.sec", mag)],
        "both": [("mag.sec", mag), ("volt.csv", volt)],
        "binary": [("junk.bin", b"\xff\xfe\x00time")],
        "late": [("mag.sec", mag), ("volt.csv", voltmeter_csv(
            T0 + timedelta(hours=2), np.arange(0.0, 10.0), np.zeros(10)))],
        "empty": [("mag.sec", mag), ("empty.csv", "time,voltage_v\n2026-12-13T01:00:00Z,\n")],
    }[files]
    response = import_files(client, auth_headers, system, chosen, **form)
    assert response.status_code == 422, response.text
    assert message in response.json()["detail"]


def test_import_needs_a_technician(client, system):
    from tests.helpers import bearer, make_user

    auditor = bearer(client, *make_user("auditor"))
    _, mag, _ = good_logs()
    response = import_files(client, auditor, system, [("mag.sec", mag)])
    assert response.status_code == 403


def test_imported_ptb_record_solves_to_the_coil_constant(client, auth_headers, system,
                                                         celery_worker):
    """Magnetometer (IAGA-2002, 1 Hz, F only, two dropouts) + voltmeter log over R1 (CSV,
    2 Hz, its own clock phase) → merged → steps detected → solved by the solve worker."""
    repetitions = 10
    seq = ptb_sequence(repetitions=repetitions, seed=11)
    mag = iaga_text(T0, seq["t"], seq["field"], missing={40, 333})
    t_volt = np.arange(0.05, seq["t"][-1] + 1, 0.5)
    volts = seq["current"](t_volt) * R_SHUNT + seq["rng"].normal(0, 1e-6, len(t_volt))
    response = import_files(
        client, auth_headers, system,
        [("ptb-gsm19.sec", mag), ("ptb-3458a.csv", voltmeter_csv(T0, t_volt, volts))],
        shunt_ohm=R_SHUNT, max_gap_s=0.3, dead_band_s=3, drift_limit_nt=20)
    assert response.status_code == 201, response.text
    run = response.json()
    assert run["state"] == "acquired"
    report = run["parameters"]["import"]
    assert report["merge"]["channels"]["voltage_v"]["unmatched"] == 0
    assert report["files"][0]["missing"] == {"field_nt": 2}
    assert report["current"] == f"voltage_v / {R_SHUNT} Ω"
    assert report["level_detection"]["steps"] == 3 * repetitions + 1

    def solved():
        current = client.get(f"/api/v1/runs/{run['id']}", headers=auth_headers).json()
        return current if current["state"] in {"solved", "failed"} else None

    done = wait_for(solved, timeout=60, what="the imported run to be solved")
    assert done["state"] == "solved", done["error"]
    result = done["result"]
    assert result["details"]["n"] == repetitions and result["details"]["excluded"] == []
    # 0.05 nT noise, 0.01 nT resolution and 1 µV on ~1 V: the constant to about 1 ppm.
    assert result["value"] == pytest.approx(S_X, abs=0.05)
    assert 0 < result["details"]["type_a"]["standard_uncertainty"] < 0.1
    # u is the GUM budget: an import binds no instruments, so its type B rows are the
    # template's defaults (tests/api/test_budgets.py checks them against the instruments').
    assert result["standard_uncertainty"] == pytest.approx(
        result["details"]["budget"]["combined_standard_uncertainty"])


def test_export_streams_in_chunks(db_session, long_record):
    from gausslab.runs.records import record_csv

    run_id, _, channels = long_record
    chunks = list(record_csv(db_session, run_id, chunk_rows=1000))
    assert len(chunks) == 1 + 30  # header, then 30 chunks of 1000 lines
    body = io.StringIO("".join(chunks))
    header = body.readline().strip().split(",")
    assert header == ["time", "field_nt", "current_a", "quality", "step"]
    first = body.readline().strip().split(",")
    assert float(first[1]) == channels["field_nt"][0] and first[4] == ""


def test_portable_path_on_sqlite(tmp_path, monkeypatch):
    """The embedded demo's SQLite: executemany ingestion, numpy M4, the same CSV export,
    rollups."""
    from sqlalchemy import create_engine, event
    from sqlalchemy.orm import Session

    from gausslab.migrate import upgrade
    from gausslab.runs import rollups
    from gausslab.runs.records import SampleRow, decimated_record, record_csv, write_samples

    url = f"sqlite:///{tmp_path / 'demo.sqlite'}"
    upgrade(url)
    engine = create_engine(url)
    event.listen(engine, "connect", lambda c, _: c.execute("PRAGMA foreign_keys=ON"))
    with Session(engine) as session:
        run_id = empty_run(session)
        rows = [SampleRow(T0 + timedelta(milliseconds=100 * i), "field_nt",
                          49_000.0 + (i % 97) - (300.0 if i == 777 else 0.0), None)
                for i in range(3000)]
        assert write_samples(session, run_id, rows) == 3000
        session.commit()
        record = decimated_record(session, run_id, max_points=100)
        (channel,) = record.channels
        assert channel.decimated and channel.n_samples == 3000 and len(channel.time) <= 100
        assert min(channel.value) == 48_700.0 + 777 % 97 and max(channel.value) == 49_096.0
        text = "".join(record_csv(session, run_id))
        assert text.splitlines()[1] == "2026-12-13T01:00:00.000000Z,49000.0,"
        monkeypatch.setattr(rollups, "MIN_SAMPLES", 1000)  # rollups of a short record too
        assert rollups.build(session, run_id) > 0
        session.commit()
        rolled = decimated_record(session, run_id, max_points=100)
        assert rolled.channels[0].n_samples == 3000
        assert min(rolled.channels[0].value) == min(channel.value)
        assert max(rolled.channels[0].value) == max(channel.value)
        with pytest.raises(ValueError, match="row 0: time"):
            write_samples(session, run_id, [SampleRow(datetime(2026, 1, 1), "x", 1.0)])
    engine.dispose()


def test_the_magnetometer_record_exports_as_iaga2002_and_reads_back(client, auth_headers,
                                                                    db_session, long_record):
    from gausslab.runs.models import Sample
    from gausslab.runs.records import parse_iaga2002

    run_id, _, _ = long_record
    response = client.get(f"/api/v1/runs/{run_id}/record.iaga2002", headers=auth_headers)
    assert response.status_code == 200, response.text
    assert f'filename="run-{run_id}.sec"' in response.headers["content-disposition"]
    body = response.text
    header, data = body.split("DATE ", 1)
    assert all(len(line) == 70 and line.endswith("|") for line in header.splitlines())
    assert len(("DATE " + data).splitlines()[0]) == 70
    parsed = parse_iaga2002(body, name="export.sec")
    stored = db_session.execute(
        select(Sample.time, Sample.value).where(Sample.run_id == run_id,
                                                Sample.channel == "field_nt")
        .order_by(Sample.time)).all()
    assert list(parsed.channels) == ["field_nt"]
    assert len(parsed.time_us) == len(stored)
    epoch = datetime(1970, 1, 1, tzinfo=UTC)
    expected_us = [(t - epoch) // timedelta(milliseconds=1) * 1000 for t, _ in stored]  # ms
    assert parsed.time_us.tolist() == expected_us
    assert np.abs(parsed.channels["field_nt"] - [v for _, v in stored]).max() <= 0.005 + 1e-9


def test_an_iaga2002_export_needs_a_magnetometer_record(client, auth_headers, db_session):
    run_id = empty_run(db_session)
    response = client.get(f"/api/v1/runs/{run_id}/record.iaga2002", headers=auth_headers)
    assert response.status_code == 422
    assert "no magnetometer record" in response.json()["detail"]


def test_an_import_binds_the_instruments_calibrated_over_the_record(client, auth_headers, system):
    """The instruments of an imported record are checked against the record's dates, not
    today's, and the run records the certificate in force then."""
    def instrument(calibrated: str, due: str) -> dict:
        created = client.post("/api/v1/instruments", headers=auth_headers, json={
            "kind": "voltmeter", "make": "Agilent", "model": "3458A",
            "serial": f"IMP-{secrets.token_hex(4)}", "calibration_interval_days": 365})
        assert created.status_code == 201, created.text
        added = client.post(f"/api/v1/instruments/{created.json()['id']}/certificates",
                            headers=auth_headers, json={
                                "issuer": "PTB", "certificate_number": secrets.token_hex(5),
                                "calibration_date": calibrated, "due_date": due})
        assert added.status_code == 201, added.text
        return created.json() | {"certificate": added.json()}

    good = instrument("2026-06-01", "2027-06-01")
    lapsed = instrument("2025-11-01", "2026-12-01")  # due before the record (13 Dec 2026)
    _, mag, volt = good_logs()

    def post(ids):
        return client.post(
            "/api/v1/runs/import", headers=auth_headers,
            data={"coil_system_id": str(system["id"]), "axis": "X", "current_a": str(CURRENT),
                  "shunt_ohm": str(R_SHUNT), "instrument_ids": [str(i) for i in ids]},
            files=[("files", ("mag.sec", mag.encode(), "text/plain")),
                   ("files", ("volt.csv", volt.encode(), "text/plain"))])

    refused = post([good["id"], lapsed["id"]])
    assert refused.status_code == 422
    assert "was due for calibration on 2026-12-01, before the record ended (2026-12-13)" in (
        refused.json()["detail"])
    done = post([good["id"]])
    assert done.status_code == 201, done.text
    [used] = done.json()["instruments"]
    assert used["id"] == good["id"]
    assert used["certificate_in_force"]["id"] == good["certificate"]["id"]
