"""Solving orthogonality, magnetometer and ambient-survey runs from the stored record.

Synthetic runs are made with the virtual lab's physics (``World``, ``FluxgateEmulator``),
carried out step by step as the station does, stored in PostgreSQL as Run + RunStep +
Sample rows and solved by the worker's ``solve``: each must recover the truth within its
stated uncertainty. One orthogonality run goes end to end through the API, the station
worker and the virtual lab.
"""

import math
import secrets
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from sqlalchemy import insert

from gausslab.runs import plans
from gausslab.runs.acquisition import current_channel
from gausslab.runs.plans import PlannedStep
from gausslab.science.magnetometer import axis_angles_deg
from gausslab.sim.fluxgate import DELTA_DEG, FluxgateEmulator
from gausslab.sim.world import TRUE_CONSTANTS_NT_PER_A, World
from tests.workers.runs import wait_finished

#: the demo coil system's approximate constants (seed.py), nT/A
APPROX_NT_PER_A = {"X": 46500.0, "Y": 48140.0, "Z": 49850.0}
T0 = datetime(2026, 3, 1, 1, 0, tzinfo=UTC)
CYCLE_S = 3.0  # GSM-19 cycle of the virtual lab
DWELL_S, DEAD_BAND_S = 20.0, 3.0


@dataclass
class Recorded:
    steps: list[dict] = field(default_factory=list)
    samples: list[dict] = field(default_factory=list)


def carry_out(world: World, plan: list[PlannedStep], *, fluxgate: FluxgateEmulator | None = None,
              abandon: tuple[int, ...] = (), dwell_s: float = DWELL_S, gap_s: float = 1.0,
              t0: datetime = T0, dead_band_spike_nt: float = 0.0) -> Recorded:
    """The plan on the world as a station records it: per step the currents set, a scalar
    reading every cycle with the measured currents (and the device under test, with its own
    timestamp). A planned step in ``abandon`` is first interrupted by a 300 nT disturbance
    and kept as abandoned, then recorded again as the next step index."""
    axes = list(plan[0].currents_a)
    out, t, index = Recorded(), t0, 0
    for k, planned in enumerate(plan):
        for interrupted in ([True, False] if k in abandon else [False]):
            for axis in axes:
                world.set_current(axis, planned.current(axis), at=t)
            world.disturbance_nt = np.array([0.0, 0.0, 300.0 if interrupted else 0.0])
            end = t + timedelta(seconds=dwell_s / 2 if interrupted else dwell_s)
            at = t + timedelta(seconds=0.5)
            while at < end:
                total, quality = world.measure_total_field(at)
                if at < t + timedelta(seconds=DEAD_BAND_S):
                    total += dead_band_spike_nt  # settling: must not be used
                row = {"time": at, "step": index}
                out.samples += [row | {"channel": "field_nt", "value": total},
                                row | {"channel": "quality", "value": float(quality)}]
                out.samples += [row | {"channel": current_channel(axis, len(axes)),
                                       "value": world.sample_current_a(axis)} for axis in axes]
                if fluxgate is not None:
                    stamped = at + timedelta(seconds=0.05)
                    dut, overload = fluxgate.sample(stamped)
                    out.samples += [{"time": stamped, "step": index, "channel": f"dut_{c}_nt",
                                     "value": float(v)} for c, v in zip("uvw", dut)]
                    out.samples.append({"time": stamped, "step": index,
                                        "channel": "dut_overload",
                                        "value": float(overload.any())})
                at += timedelta(seconds=CYCLE_S)
            out.steps.append({
                "index": index, "repetition": planned.repetition,
                "currents": {axis: planned.current(axis) for axis in axes},
                "started_at": t, "ended_at": end,
                "status": "abandoned" if interrupted else "complete",
                "note": "interlock: ambient disturbance" if interrupted else None,
            })
            index += 1
            t = end + timedelta(seconds=gap_s)
    world.disturbance_nt = np.zeros(3)
    return out


def store(session, procedure: str, recorded: Recorded, parameters: dict,
          *, abandon_all_from: int | None = None) -> int:
    """An acquired run with its steps and samples (``abandon_all_from``: steps from this
    index on are marked abandoned, as a run interrupted for good)."""
    from gausslab.auth.models import User
    from gausslab.lab.models import CoilAxis, CoilSystem
    from gausslab.runs.models import Run, RunState, RunStep, Sample

    tag = secrets.token_hex(4)
    system = CoilSystem(name=f"solve-{tag}", kind="braunbek", axes=[
        CoilAxis(name=a, orientation="-", approx_constant_nt_per_a=c, resistance_ohm=12.0,
                 max_current_a=1.2) for a, c in APPROX_NT_PER_A.items()])
    user = User(email=f"solve-{tag}@lab.example", password_hash="-", role="technician")
    run = Run(procedure=procedure, state=RunState.acquired, coil_system=system, operator=user,
              station="synthetic", parameters={"dwell_s": DWELL_S, "dead_band_s": DEAD_BAND_S}
              | parameters)
    session.add(run)
    session.flush()
    for step in recorded.steps:
        step = dict(step)
        if abandon_all_from is not None and step["index"] >= abandon_all_from:
            step |= {"status": "abandoned", "note": "the run ended during the step (failed)"}
        session.add(RunStep(run_id=run.id, **step))
    session.execute(insert(Sample), [s | {"run_id": run.id} for s in recorded.samples])
    session.commit()
    return run.id


def solved(session, run_id):
    from gausslab.db import session_factory
    from gausslab.runs.models import Run
    from gausslab.runs.solving import solve

    state = solve(session_factory(), run_id)
    session.expire_all()
    run = session.get(Run, run_id)
    assert run.state == state
    return run


def orthogonality_plan(repetitions: int = 8) -> list[PlannedStep]:
    return plans.orthogonality(axes=("X", "Y"),
                               combinations_a=plans.polarity_combinations((0.5, 0.5)),
                               repetitions=repetitions)


def ambient_in_frame(world: World, t: datetime) -> tuple[float, float]:
    """|δ| and γ of the ambient field at ``t`` in the X–Y frame (X along x, Y in xy)."""
    b = world.ambient_nt(t)
    return (math.degrees(math.asin(abs(b[2]) / np.linalg.norm(b))),
            math.degrees(math.atan2(b[1], b[0])))


# -- orthogonality --------------------------------------------------------------------------
@pytest.mark.parametrize("calibrated", [False, True], ids=["approximate", "calibrated"])
def test_orthogonality_recovers_the_true_angle(db_session, calibrated):
    world = World(seed=11)
    truth = world.axis_angle_deg("X", "Y")
    assert truth == pytest.approx(89.988, abs=1e-9)
    parameters = {"axes": ["X", "Y"], "current_a": [0.5, 0.5], "repetitions": 8}
    if calibrated:
        parameters["constants_nt_per_a"] = {a: TRUE_CONSTANTS_NT_PER_A[a] for a in "XY"}
    run = solved(db_session, store(db_session, "orthogonality",
                                   carry_out(world, orthogonality_plan()), parameters))
    assert run.state == "solved", run.error
    result = run.result
    assert (result.quantity, result.unit) == ("angle between axes X and Y", "deg")
    details = result.details
    assert details["n"] == 8 and details["excluded"] == []
    assert "s/sqrt(n_eff)" in details["uncertainty_basis"]
    # u combines the type A scatter of the repetitions with the type B rows of the run's
    # budget (here the template defaults: the current source's ±(300 ppm + 100 ppm of 1 A)
    # readback dominates); the type A part alone is what u was before the budget.
    u, u_a = result.standard_uncertainty, details["type_a"]["standard_uncertainty"]
    assert 0 < u_a < 0.005 and details["type_a"]["degrees_of_freedom"] == pytest.approx(
        details["n_effective"] - 1)
    assert u_a < u < 0.02
    assert abs(result.value - truth) < 3 * u_a
    assert result.value == pytest.approx(np.mean(details["per_repetition_deg"]))
    assert result.expanded_uncertainty == pytest.approx(result.coverage_factor * u)
    # type B (infinite degrees of freedom) dominates: ν_eff is large, k = 2
    assert details["degrees_of_freedom"] > 50 and result.coverage_factor == 2.0
    assert details["coverage"].startswith("k = 2 (normal distribution")
    # The ambient direction in the frame of the two axes (|δ| out of their plane).
    elevation, azimuth = ambient_in_frame(world, T0 + timedelta(minutes=3))
    assert details["ambient_elevation_deg"] == pytest.approx(elevation, abs=0.01)
    assert details["ambient_azimuth_deg"] == pytest.approx(azimuth, abs=0.01)
    for rep in details["repetitions"]:
        assert rep["residual_rms_nt"] < 5 * rep["noise_nt"]
        assert set(rep) >= {"repetition", "time", "time_s", "angle_deg", "ambient_nt",
                            "ambient_elevation_deg", "ambient_azimuth_deg", "steps"}
    assert details["coil"]["constants_nt_per_a"] == (
        {a: TRUE_CONSTANTS_NT_PER_A[a] for a in "XY"} if calibrated
        else {"X": 46500.0, "Y": 48140.0})
    assert any("approximate" in n for n in details["notes"]) is not calibrated


def test_orthogonality_ignores_abandoned_steps(db_session):
    world = World(seed=12)
    recorded = carry_out(world, orthogonality_plan(), abandon=(2, 5, 11))
    abandoned = [s["index"] for s in recorded.steps if s["status"] == "abandoned"]
    assert len(abandoned) == 3
    run = solved(db_session, store(db_session, "orthogonality", recorded,
                                   {"axes": ["X", "Y"], "current_a": [0.5, 0.5]}))
    assert run.state == "solved", run.error
    details = run.result.details
    assert [index for index, _ in details["abandoned_steps"]] == abandoned
    used = {i for rep in details["repetitions"] for i in rep["steps"]}
    assert not used & set(abandoned)
    assert details["n"] == 8 and details["excluded"] == []
    # The 300 nT disturbance in the abandoned steps would wreck the angle if it were used.
    assert abs(run.result.value - 89.988) < 3 * run.result.standard_uncertainty


def test_orthogonality_single_repetition_uses_the_fit_covariance(db_session):
    world = World(seed=13)
    run = solved(db_session, store(db_session, "orthogonality",
                                   carry_out(world, orthogonality_plan(repetitions=1)),
                                   {"axes": ["X", "Y"], "current_a": [0.5, 0.5]}))
    assert run.state == "solved", run.error
    result = run.result
    assert result.details["n"] == 1
    assert "Levenberg–Marquardt covariance" in result.details["uncertainty_basis"]
    # Four combinations, three unknowns: the type A part has one degree of freedom; the
    # type B rows of the budget raise ν_eff (Welch–Satterthwaite) and u.
    type_a = result.details["type_a"]
    assert type_a["degrees_of_freedom"] == 1
    assert 0 < type_a["standard_uncertainty"] < 0.01
    assert result.details["degrees_of_freedom"] > 1
    assert type_a["standard_uncertainty"] < result.standard_uncertainty < 0.03
    assert abs(result.value - 89.988) < 3 * result.standard_uncertainty


def test_orthogonality_with_wrong_constants_is_refused(db_session):
    """Constants 1 % off leave a residual far above the noise: every repetition is refused
    (the science library's test) and the run fails saying why."""
    wrong = {"X": TRUE_CONSTANTS_NT_PER_A["X"] * 1.01, "Y": TRUE_CONSTANTS_NT_PER_A["Y"]}
    run = solved(db_session, store(db_session, "orthogonality",
                                   carry_out(World(seed=14), orthogonality_plan(repetitions=2)),
                                   {"axes": ["X", "Y"], "constants_nt_per_a": wrong}))
    assert run.state == "failed" and run.result is None
    assert run.error.startswith("solve failed: no usable repetition (repetition 0: residual rms")
    assert "check coil constants" in run.error and "repetition 1:" in run.error


def test_orthogonality_with_too_few_complete_steps_fails_clearly(db_session):
    recorded = carry_out(World(seed=15), orthogonality_plan(repetitions=3))
    # Interrupted for good after the opening zero and two combinations.
    run = solved(db_session, store(db_session, "orthogonality", recorded,
                                   {"axes": ["X", "Y"]}, abandon_all_from=3))
    assert run.state == "failed" and run.result is None
    assert run.error == (
        "solve failed: an orthogonality solve needs a zero step and at least 3 current "
        "combinations with readings; it has 1 zero step(s) and 2 combination(s) with "
        "readings; the run has 3 complete step(s) and 13 abandoned")


# -- magnetometer ---------------------------------------------------------------------------
@pytest.fixture
def fluxgate_world():
    from gausslab.hardware.clock import AcceleratedClock

    world = World(seed=21)
    fluxgate = FluxgateEmulator(world, AcceleratedClock(0.0, T0, 1.0), seed=22)
    yield world, fluxgate
    fluxgate.stop()  # never started: closes its pty


def magnetometer_parameters(world: World) -> dict:
    return {
        "axes": ["X", "Y", "Z"], "field_ut": 25.0,
        "constants_nt_per_a": dict(TRUE_CONSTANTS_NT_PER_A),
        "angles_deg": {"XY": world.axis_angle_deg("X", "Y"),
                       "XZ": world.axis_angle_deg("X", "Z"),
                       "YZ": world.axis_angle_deg("Y", "Z")},
    }


def test_magnetometer_recovers_the_device_under_test(db_session, fluxgate_world):
    world, fluxgate = fluxgate_world
    plan = plans.magnetometer(constants_nt_per_a=APPROX_NT_PER_A, repetitions=8)
    recorded = carry_out(world, plan, fluxgate=fluxgate, abandon=(9,))
    run = solved(db_session, store(db_session, "magnetometer", recorded,
                                   magnetometer_parameters(world)))
    assert run.state == "solved", run.error
    result = run.result
    assert (result.quantity, result.unit) == ("magnetometer calibration", "1")
    details = result.details
    assert details["n"] == 8 and details["excluded"] == []
    assert "sensitivity of sensor axis U" in details["headline"]
    assert not any("approximate" in n or "90°" in n for n in details["notes"])
    assert len(details["abandoned_steps"]) == 1
    q = details["quantities"]
    assert result.value == q["sensitivity_U"]["value"] == details["sensitivities"][0]
    assert result.standard_uncertainty == q["sensitivity_U"]["standard_uncertainty"]
    truth = {
        **{f"sensitivity_{a}": s for a, s in zip("UVW", fluxgate.sensitivity)},
        **{f"offset_{a}_nt": o for a, o in zip("UVW", fluxgate.offset_nt)},
        **dict(zip(("angle_UV_deg", "angle_UW_deg", "angle_VW_deg"),
                   axis_angles_deg(axes=fluxgate.axes))),
        **{f"delta{k}_deg": d for k, d in zip((1, 2, 3), DELTA_DEG)},
    }
    for name, value in truth.items():
        got = q[name]
        assert len(got["per_repetition"]) == 8
        assert got["value"] == pytest.approx(np.mean(got["per_repetition"]))
        assert 0 < got["standard_uncertainty"], name
        assert abs(got["value"] - value) < 3 * got["standard_uncertainty"], (name, got, value)
    # The truth to the level the thesis works at: 1e-5 in scale, 0.1 nT, 0.002°.
    assert np.allclose(details["sensitivities"], fluxgate.sensitivity, atol=1e-5)
    assert np.allclose(details["offsets_nt"], fluxgate.offset_nt, atol=0.1)
    assert np.allclose(details["olsen_deltas_deg"], DELTA_DEG, atol=0.002)
    assert np.allclose(details["overall_fit"]["sensor_axes_in_coil_frame"], fluxgate.axes,
                       atol=1e-5)
    # The ambient direction from the scalar magnetometer and the calibrated coil.
    b = world.ambient_nt(T0)
    assert np.allclose(details["ambient_unit_vector"], b / np.linalg.norm(b), atol=1e-4)
    assert details["ambient_direction_norm"] == pytest.approx(1.0, abs=1e-4)


def test_magnetometer_falls_back_to_approximate_coil_parameters(db_session, fluxgate_world):
    world, fluxgate = fluxgate_world
    plan = plans.magnetometer(constants_nt_per_a=APPROX_NT_PER_A, repetitions=2)
    run = solved(db_session, store(db_session, "magnetometer",
                                   carry_out(world, plan, fluxgate=fluxgate),
                                   {"axes": ["X", "Y", "Z"]}))
    assert run.state == "solved", run.error
    details = run.result.details
    assert details["coil"]["angles_deg"] == {"XY": 90.0, "XZ": 90.0, "YZ": 90.0}
    notes = " ".join(details["notes"])
    assert "approximate constants" in notes and "taken as 90°" in notes
    # Within the approximate constants' 6e-5 of the true scale.
    assert run.result.value == pytest.approx(fluxgate.sensitivity[0], rel=2e-4)


def test_magnetometer_with_too_few_complete_steps_fails_clearly(db_session, fluxgate_world):
    world, fluxgate = fluxgate_world
    plan = plans.magnetometer(constants_nt_per_a=APPROX_NT_PER_A, repetitions=1)
    run = solved(db_session, store(db_session, "magnetometer",
                                   carry_out(world, plan, fluxgate=fluxgate),
                                   magnetometer_parameters(world), abandon_all_from=4))
    assert run.state == "failed" and run.result is None
    assert run.error == (
        "solve failed: a magnetometer calibration needs a zero step and at least 4 field "
        "vectors with readings of both magnetometers; it has 1 zero step(s) and 3 field "
        "vector(s) with readings; the run has 4 complete step(s) and 5 abandoned")


# -- ambient survey -------------------------------------------------------------------------
def test_ambient_survey_windows_and_quietest_hour(db_session):
    world = World(seed=31, site_noise_nt=0.4, site_noise_correlation_s=30.0)
    window_s, per_hour = 300.0, 12
    plan = plans.ambient_survey(axes=["X", "Y", "Z"], repetitions=3 * per_hour)
    # A noisy first hour (traffic): add a 3 nT step every other reading.
    recorded = carry_out(world, plan, dwell_s=window_s, gap_s=0.0, dead_band_spike_nt=500.0)
    for s in recorded.samples:
        if s["channel"] == "field_nt" and s["time"] < T0 + timedelta(hours=1):
            s["value"] += 3.0 * (int(s["time"].timestamp() / CYCLE_S) % 2)
    run = solved(db_session, store(db_session, "ambient_survey", recorded,
                                   {"axes": ["X", "Y", "Z"], "dwell_s": window_s}))
    assert run.state == "solved", run.error
    result = run.result
    assert (result.quantity, result.unit) == ("ambient field variation u(B)", "nT")
    details = result.details
    # The windows are the steps: the peak-to-peak of each step's readings after its dead band
    # (the 500 nT settling readings inside it are not used).
    expected = []
    for step in recorded.steps:
        values = [s["value"] for s in recorded.samples
                  if s["channel"] == "field_nt" and s["step"] == step["index"]
                  and s["time"] >= step["started_at"] + timedelta(seconds=DEAD_BAND_S)]
        expected.append(max(values) - min(values))
    windows = details["windows"]
    assert [w["peak_to_peak_nt"] for w in windows] == pytest.approx(expected)
    assert [w["start"] for w in windows] == [s["started_at"].isoformat() for s in recorded.steps]
    u_windows = np.array(expected) / (2 * math.sqrt(3))
    assert result.value == pytest.approx(np.median(u_windows))
    assert details["typical_u_nt"] == pytest.approx(np.median(u_windows))
    assert details["worst_u_nt"] == pytest.approx(u_windows.max())
    assert details["skipped_windows"] == []
    assert details["quietest_hour_utc"] in (2, 3)
    hourly = details["hourly_median_peak_to_peak_nt"]
    assert hourly[1] > 3.0 > hourly[details["quietest_hour_utc"]]
    assert details["hourly_windows"][1:4] == [per_hour] * 3
    assert 0 < result.standard_uncertainty < result.value
    assert details["n"] == 3 * per_hour


def test_ambient_survey_without_complete_steps_fails_clearly(db_session):
    plan = plans.ambient_survey(axes=["X", "Y", "Z"], repetitions=2)
    run = solved(db_session, store(db_session, "ambient_survey",
                                   carry_out(World(seed=32), plan, dwell_s=60.0),
                                   {"axes": ["X", "Y", "Z"], "dwell_s": 60.0},
                                   abandon_all_from=0))
    assert run.state == "failed"
    assert run.error == "solve failed: the run recorded no complete steps (2 abandoned)"


# -- end to end -----------------------------------------------------------------------------
def test_orthogonality_run_end_to_end(client, auth_headers, demo_system, celery_worker,
                                      virtual_lab):
    body = {"procedure": "orthogonality", "axes": ["X", "Y"], "current_a": [0.5, 0.5],
            "repetitions": 3, "dwell_s": 20, "coil_system_id": demo_system["id"]}
    response = client.post("/api/v1/runs", json=body, headers=auth_headers)
    assert response.status_code == 201, response.text
    run = wait_finished(client, auth_headers, response.json()["id"], timeout=120)
    assert run["state"] == "solved", run["error"]
    result = run["result"]
    assert result["quantity"] == "angle between axes X and Y" and result["unit"] == "deg"
    assert result["details"]["n"] == 3
    truth = virtual_lab.world.axis_angle_deg("X", "Y")
    assert truth == pytest.approx(89.988)
    # The brief's 0.05°; the virtual lab allows far better (0.05 nT noise on ~50 µT, the
    # demo's approximate constants within 6e-5 of the true ones, cancelled to first order
    # by the four polarity combinations): a few 1e-4°.
    assert abs(result["value"] - truth) < 0.05
    assert abs(result["value"] - truth) < 0.002
    # the type A part (the scatter of the repetitions); u adds the budget's type B rows
    type_a = result["details"]["type_a"]["standard_uncertainty"]
    assert 0 < type_a < 0.002
    assert type_a < result["standard_uncertainty"] < 0.02
    assert result["budget_id"] is not None and result["details"]["monte_carlo"]["trials"] > 0
    source = virtual_lab.current_sources["Y"]
    assert source.setpoint_a == 0.0 and source.output_on is False


def test_the_orthogonality_result_carries_the_fits_covariance(db_session):
    """(α, |δ|, γ) of the joint fit: a symmetric positive semi-definite 3×3 matrix whose
    first diagonal element is the mean of the repetitions' fit variances of the angle."""
    run = solved(db_session, store(db_session, "orthogonality",
                                   carry_out(World(seed=14), orthogonality_plan(repetitions=3)),
                                   {"axes": ["X", "Y"], "current_a": [0.5, 0.5]}))
    assert run.state == "solved", run.error
    details = run.result.details
    covariance = np.array(details["covariance_fit_deg2"]["matrix"])
    assert details["covariance_fit_deg2"]["parameters"][0] == "angle_deg"
    assert covariance.shape == (3, 3)
    np.testing.assert_allclose(covariance, covariance.T, rtol=1e-12, atol=0)
    assert np.linalg.eigvalsh(covariance).min() >= -1e-15 * np.abs(covariance).max()
    fit_u = [r["fit_standard_uncertainty_deg"] for r in details["repetitions"]
             if r.get("accepted")]
    assert covariance[0, 0] == pytest.approx(np.mean(np.square(fit_u)), rel=1e-9)
