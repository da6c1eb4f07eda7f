"""The orthogonality solve evaluates the run's uncertainty budget (SCIENCE §2, §6, §7).

The corrected double-coil model at the mean readings of the combinations, with the budget
rows resolved for the run (the current source's readback, the magnetometer's accuracy, the
ambient stability, the two coil constants) and the type A repeatability of the angle as
inputs: GUM with implicit-function sensitivities, validated by a Monte Carlo that solves the
model in every trial. Runs are made as tests/workers/test_procedure_solves.py makes them
(the virtual lab's physics, stored and solved by the worker's ``solve`` in this process),
and from the thesis's PTB sequences (Tables 15–17 → Table 18).
"""

import math
import secrets
from datetime import timedelta

import numpy as np
import pytest
from sqlalchemy import insert

from gausslab.runs import plans
from gausslab.runs.acquisition import current_channel
from tests.workers.test_procedure_solves import (
    CYCLE_S,
    DEAD_BAND_S,
    DWELL_S,
    T0,
    Recorded,
    World,
    carry_out,
    orthogonality_plan,
    solved,
    store,
)

PARAMETERS = {"axes": ["X", "Y"], "current_a": [0.5, 0.5], "repetitions": 8}
#: the built-in template's rows (budgets/defaults.py) that apply when the run has no
#: instruments, site or parameter set: ±(300 ppm of reading + 100 ppm of 1 A) readback,
#: ±0.1 nT magnetometer, ±1 nT ambient, u = 5 nT/A per coil constant
DEFAULT_CURRENT_PPM, DEFAULT_CURRENT_RANGE_PPM = 300.0, 100.0
DEFAULT_MAGNETOMETER_NT, DEFAULT_STABILITY_NT, DEFAULT_CONSTANT_U = 0.1, 1.0, 5.0


def budget_of(client, headers, run_id) -> dict:
    response = client.get(f"/api/v1/runs/{run_id}/budget", headers=headers)
    assert response.status_code == 200, response.text
    return response.json()


def rows_by_key(rows) -> dict[str, dict]:
    return {row["key"]: row for row in rows}


def direct_gum(details: dict, *, current_ppm=DEFAULT_CURRENT_PPM,
               current_range_ppm=DEFAULT_CURRENT_RANGE_PPM,
               magnetometer_nt=DEFAULT_MAGNETOMETER_NT, stability_nt=DEFAULT_STABILITY_NT,
               constants_u=(DEFAULT_CONSTANT_U, DEFAULT_CONSTANT_U)):
    """u_c, ν_eff and the budget of the science library's own chain model at the readings the
    solve reports, with the instruments given directly (not through the budget rows): the
    readback as a "voltmeter" over a unit shunt of no uncertainty, plus the type A part."""
    from gausslab.science.gum import welch_satterthwaite
    from gausslab.science.measurement import Magnetometer, Shunt, Voltmeter
    from gausslab.science.orthogonality import orthogonality_budget, orthogonality_chain_model

    r = details["budget"]["readings"]
    readback = Voltmeter(range_v=1.0, gain_ppm=current_ppm, range_ppm=current_range_ppm)
    model = orthogonality_chain_model(
        voltages_v=np.array(r["currents_a"]) * 1.0, shunts=(Shunt(1.0, 0.0), Shunt(1.0, 0.0)),
        voltmeters=(readback, readback), field_nt=r["field_nt"], ambient_nt=r["ambient_nt"],
        magnetometer=Magnetometer(magnetometer_nt, stability_nt),
        constants_nt_per_a=[details["coil"]["constants_nt_per_a"][a] for a in details["axes"]],
        constants_u_nt_per_a=list(constants_u))
    solve = orthogonality_budget(model=model)
    u_a, dof_a = (details["type_a"]["standard_uncertainty"],
                  details["type_a"]["degrees_of_freedom"])
    u = math.hypot(solve.combined_standard_uncertainty, u_a)
    nu = welch_satterthwaite(
        contributions=np.array([*(row.contribution for row in solve.rows), u_a]),
        degrees_of_freedom=np.array([*(row.degrees_of_freedom for row in solve.rows), dof_a]),
        combined_standard_uncertainty=u)
    return u, nu, solve


def test_the_solve_evaluates_the_budget_as_gum_says(client, auth_headers, db_session):
    from gausslab.budgets.models import RunBudget
    from gausslab.runs.solving import ORTHOGONALITY_MONTE_CARLO_TRIALS
    from gausslab.science.coil_constant import effective_sample_size
    from gausslab.science.gum import certificate_coverage_factor

    run_id = store(db_session, "orthogonality", carry_out(World(seed=11), orthogonality_plan()),
                   PARAMETERS)
    run = solved(db_session, run_id)
    result, details = run.result, run.result.details
    # Nobody read the budget: the solve resolved version 1 from the template and used it.
    used = db_session.get(RunBudget, result.budget_id)
    assert (used.run_id, used.version, used.created_by_id) == (run_id, 1, None)
    table = details["budget"]
    assert (table["budget_id"], table["version"], table["unit"]) == (used.id, 1, "deg")
    served = client.get(f"/api/v1/runs/{run_id}", headers=auth_headers).json()["result"]
    assert served["budget_id"] == used.id

    # The value is still the mean of the repetitions; the type A part their scatter.
    per_repetition = np.array(details["per_repetition_deg"])
    assert result.value == pytest.approx(per_repetition.mean(), rel=1e-15)
    n_eff, _ = effective_sample_size(values=per_repetition)
    u_a = details["type_a"]["standard_uncertainty"]
    assert u_a == pytest.approx(np.std(per_repetition, ddof=1) / math.sqrt(n_eff), rel=1e-12)
    assert details["type_a"]["degrees_of_freedom"] == pytest.approx(max(n_eff - 1, 1))

    # u: the combined u of the same model evaluated directly with the science library.
    u, nu, solve = direct_gum(details)
    assert result.standard_uncertainty >= u_a
    assert result.standard_uncertainty == pytest.approx(u, rel=1e-9)
    assert table["combined_standard_uncertainty"] == result.standard_uncertainty
    assert details["degrees_of_freedom"] == pytest.approx(nu, rel=1e-9)
    assert table["estimate"] == pytest.approx(solve.estimate, abs=1e-9)
    assert abs(table["estimate"] - result.value) < 0.1 * u_a  # the mean readings' angle
    coverage = certificate_coverage_factor(degrees_of_freedom=nu)
    assert (result.coverage_factor, details["coverage"]) == (coverage.k, coverage.basis)
    assert result.expanded_uncertainty == pytest.approx(coverage.k * u)
    assert details["standard_uncertainty_deg"] == result.standard_uncertainty

    # The budget table: every row of the run's budget with the inputs it feeds.
    rows = rows_by_key(table["rows"])
    assert list(rows) == ["current", "magnetometer", "ambient_stability", "constant_X",
                          "constant_Y", "repeatability"]
    assert rows["current"]["inputs"] == [f"I_{a}{j}" for j in range(4) for a in "XY"]
    assert rows["ambient_stability"]["inputs"] == ["B0", "B1", "B2", "B3", "B_E"]
    assert rows["magnetometer"]["inputs"] == ["B_offset"]
    assert rows["constant_X"]["inputs"] == ["S_X"] and rows["constant_Y"]["inputs"] == ["S_Y"]
    assert rows["repeatability"]["contribution"] == pytest.approx(u_a)
    assert rows["repeatability"]["sensitivity"] == 1.0
    assert sum(r["share"] for r in rows.values()) == pytest.approx(1.0)
    inputs = {i["name"]: i for i in table["inputs"]}
    current = table["readings"]["currents_a"][0][0]
    assert inputs["I_X0"]["estimate"] == current
    assert inputs["I_X0"]["scale"] == pytest.approx(1e-6 * (300 * abs(current) + 100),
                                                    rel=1e-12)
    assert inputs["S_X"]["estimate"] == details["coil"]["constants_nt_per_a"]["X"]
    assert inputs["S_X"]["standard_uncertainty"] == DEFAULT_CONSTANT_U
    assert inputs["alpha_rep"]["uncertainty_type"] == "A"
    # the chain model's names: coil A = X, B = Y; V over a unit shunt = I
    chain = {row.quantity: row for row in solve.rows}
    for mine, theirs in (("I_X0", "V_A0"), ("I_Y3", "V_B3"), ("B2", "B2"), ("B_E", "B_E"),
                         ("B_offset", "B_offset"), ("S_X", "S_A"), ("S_Y", "S_B")):
        assert inputs[mine]["sensitivity"] == pytest.approx(chain[theirs].sensitivity,
                                                            rel=1e-9, abs=1e-15)
        assert inputs[mine]["standard_uncertainty"] == pytest.approx(
            chain[theirs].standard_uncertainty, rel=1e-12)
    readings = table["readings"]
    assert readings["commanded_a"] == [[0.5, 0.5], [0.5, -0.5], [-0.5, 0.5], [-0.5, -0.5]]
    assert readings["repetitions"] == [8, 8, 8, 8]

    # Monte Carlo of the full model, every trial solved: its interval contains the value and
    # the GUM validation is recorded.
    mc = details["monte_carlo"]
    assert (mc["trials"], mc["failed_trials"]) == (ORTHOGONALITY_MONTE_CARLO_TRIALS, 0)
    assert mc["seed"] == 20_261_214 and mc["elapsed_s"] > 0
    low, high = mc["interval_95"]
    assert low < result.value < high
    short_low, short_high = mc["shortest_interval_95"]
    assert short_low < result.value < short_high
    check = mc["validation"]
    assert set(check) == {"d_low", "d_high", "tolerance", "n_dig", "validated"}
    assert mc["gum_validated"] is details["gum_validated"] is check["validated"] is True
    assert check["d_low"] <= check["tolerance"] and check["d_high"] <= check["tolerance"]
    assert mc["gum_interval_95"] == pytest.approx(
        [table["estimate"] - table["expanded_uncertainty_95"],
         table["estimate"] + table["expanded_uncertainty_95"]])
    assert mc["standard_uncertainty"] == pytest.approx(u, rel=0.02)
    assert len(mc["histogram"]["counts"]) == 60 and len(mc["histogram"]["edges"]) == 61
    # the central 99.9 % of the trials, the far tails counted apart; both 95 % intervals in it
    histogram = mc["histogram"]
    assert sum(histogram["counts"]) + histogram["outside"] == mc["trials"] - mc["failed_trials"]
    assert histogram["outside"] <= 0.001 * mc["trials"] + 2
    assert histogram["edges"][0] < min(mc["interval_95"][0], mc["shortest_interval_95"][0])
    assert histogram["edges"][-1] > max(mc["interval_95"][1], mc["shortest_interval_95"][1])
    assert "GUM (JCGM 100)" in details["uncertainty_basis"]
    assert f"budget version {used.version}" in details["method"]


def test_editing_budget_rows_changes_the_angle_u_as_gum_predicts(client, auth_headers,
                                                                   db_session):
    """The same record solved three times: as resolved; with both coil constants' u ×10; with
    a current source ten times better. GUM predicts each u from the first run's table."""
    runs = [store(db_session, "orthogonality",
                  carry_out(World(seed=16), orthogonality_plan(repetitions=4)),
                  PARAMETERS | {"repetitions": 4}) for _ in range(3)]
    _, wide, better = runs
    for run_id, change in (
            (wide, lambda row: row | {"standard_uncertainty": 10 * row["standard_uncertainty"]}
             if row["key"].startswith("constant_") else row),
            (better, lambda row: row | {"accuracy": [
                {"kind": "ppm_of_reading", "ppm": 30},
                {"kind": "ppm_of_range", "ppm": 10, "range": 1, "unit": "A"}]}
             if row["key"] == "current" else row)):
        budget = budget_of(client, auth_headers, run_id)
        edited = client.post(f"/api/v1/runs/{run_id}/budget", headers=auth_headers, json={
            "version": 1, "rows": [change(dict(row)) for row in budget["rows"]]})
        assert edited.status_code == 201, edited.text
    results = [solved(db_session, run_id).result for run_id in runs]
    base, wider, improved = results
    assert [r.budget_id is not None for r in results] == [True] * 3
    # the same record: the same value and type A part
    assert wider.value == improved.value == base.value
    tables = [rows_by_key(r.details["budget"]["rows"]) for r in results]
    constants = ("constant_X", "constant_Y")
    for key in constants:
        assert tables[1][key]["contribution"] == pytest.approx(
            10 * tables[0][key]["contribution"], rel=1e-9)
        assert tables[1][key]["source"] == "entered"
    assert tables[2]["current"]["contribution"] == pytest.approx(
        tables[0]["current"]["contribution"] / 10, rel=1e-9)
    u0 = base.standard_uncertainty
    # u² grows by 99 (c·u)² per constant, and loses 99 % of the current's (c·u)²
    assert wider.standard_uncertainty ** 2 == pytest.approx(
        u0 ** 2 + 99 * sum(tables[0][k]["contribution"] ** 2 for k in constants), rel=1e-9)
    assert wider.standard_uncertainty > u0
    assert improved.standard_uncertainty ** 2 == pytest.approx(
        u0 ** 2 - 0.99 * tables[0]["current"]["contribution"] ** 2, rel=1e-9)
    assert improved.standard_uncertainty < u0 / 2
    assert improved.details["monte_carlo"]["validation"]["validated"] in (True, False)
    # The four polarity combinations cancel the constants to first order: tiny sensitivities.
    assert abs(tables[0]["constant_X"]["sensitivity"]) < 1e-5


# -- the thesis's PTB sequences (Tables 15–17 → Table 18) ----------------------------------
# Table 14 constants (nT/A), B_E = 49 160 nT, Tables 15-17 (currents A, fields µT)
PTB_CONSTANTS = {"X": 46_498.16, "Y": 48_143.03, "Z": 49_848.24}
#: the constants' standard uncertainties of the parameter set (as tests/science use for X, Y)
PTB_CONSTANTS_U = {"X": 1.07, "Y": 1.15, "Z": 1.2}
PTB_AMBIENT_NT = 49_160.0
PTB_SEQUENCES = {
    ("X", "Y"): ([-0.96, -0.95, 0.8, 0.9], [1.2, 1.3, 1.3, -1.5], [77.80, 81.27, 95.41, 104.58]),
    ("X", "Z"): ([-1.75, 1.2, -1.4, 1.2], [-0.9, -0.8, 0.8, 0.6], [62.71, 74.98, 96.99, 106.07]),
    ("Y", "Z"): ([1.4, -1.6, 1.2, -1.3], [-0.95, -0.9, 0.5, 0.8], [71.43, 80.43, 92.14, 106.35]),
}
PTB_TABLE18_DEG = {("X", "Y"): 90.0067, ("X", "Z"): 89.9813, ("Y", "Z"): 89.9963}


def ptb_system(session):
    """A Braunbek system whose parameter set in force has the Table 14 constants."""
    from gausslab.lab.models import CoilAxis, CoilParameterSet, CoilSystem

    system = CoilSystem(name=f"PTB Braunbek {secrets.token_hex(4)}", kind="braunbek", axes=[
        CoilAxis(name=a, orientation="-", approx_constant_nt_per_a=round(c, -1),
                 resistance_ohm=12.0, max_current_a=2.0) for a, c in PTB_CONSTANTS.items()])
    session.add(system)
    session.flush()
    session.add(CoilParameterSet(
        coil_system_id=system.id, version=1,
        constants={a: {"value": c, "standard_uncertainty": PTB_CONSTANTS_U[a]}
                   for a, c in PTB_CONSTANTS.items()},
        angles={}, source_run_ids=[], note="thesis Table 14"))
    session.flush()
    return system


def ptb_record(pair, fields_nt, *, repetitions, noise_nt, seed) -> Recorded:
    """The plan of Tables 15–17 (an opening zero, the four combinations and a zero per
    repetition) recorded with ``fields_nt`` per combination, B_E in the zero steps, a reading
    every cycle with ``noise_nt`` of noise and the currents as commanded."""
    ia, ib, _ = PTB_SEQUENCES[pair]
    plan = plans.orthogonality(axes=pair, combinations_a=list(zip(ia, ib)),
                               repetitions=repetitions)
    rng = np.random.default_rng(seed)
    out, t = Recorded(), T0
    combination = dict(zip(zip(ia, ib), fields_nt))
    for index, planned in enumerate(plan):
        currents = tuple(planned.current(a) for a in pair)
        truth = combination.get(currents, PTB_AMBIENT_NT)
        end = t + timedelta(seconds=DWELL_S)
        at = t + timedelta(seconds=0.5)
        while at < end:
            row = {"time": at, "step": index}
            out.samples.append(row | {"channel": "field_nt",
                                      "value": float(truth + rng.normal(0.0, noise_nt))})
            out.samples += [row | {"channel": current_channel(a, 2), "value": c}
                            for a, c in zip(pair, currents)]
            at += timedelta(seconds=CYCLE_S)
        out.steps.append({"index": index, "repetition": planned.repetition,
                          "currents": dict(zip(pair, currents)), "started_at": t,
                          "ended_at": end, "status": "complete", "note": None})
        t = end + timedelta(seconds=1.0)
    return out


def store_ptb_run(session, pair, recorded: Recorded) -> int:
    from gausslab.auth.models import User
    from gausslab.runs.models import Run, RunState, RunStep, Sample

    run = Run(procedure="orthogonality", state=RunState.acquired, coil_system=ptb_system(session),
              operator=User(email=f"ptb-{secrets.token_hex(4)}@lab.example", password_hash="-",
                            role="technician"), station="synthetic",
              parameters={"axes": list(pair), "dwell_s": DWELL_S, "dead_band_s": DEAD_BAND_S})
    session.add(run)
    session.flush()
    for step in recorded.steps:
        session.add(RunStep(run_id=run.id, **step))
    session.execute(insert(Sample), [s | {"run_id": run.id} for s in recorded.samples])
    session.commit()
    return run.id


def ptb_data(pair):
    ia, ib, fields = PTB_SEQUENCES[pair]
    return {"currents_a": np.column_stack([ia, ib]), "field_nt": 1000.0 * np.array(fields),
            "ambient_nt": PTB_AMBIENT_NT,
            "constants_nt_per_a": np.array([PTB_CONSTANTS[a] for a in pair])}


def test_the_printed_ptb_xy_sequence_keeps_its_value(db_session):
    """Table 15 as printed (fields rounded to 10 nT), one repetition: the solve's value is the
    science library's angle of that data set, ≈ Table 18's 90.007° to the few tenths of a
    degree the rounding allows; the budget changes u, not the value."""
    from gausslab.science.orthogonality import solve_orthogonality

    pair = ("X", "Y")
    data = ptb_data(pair)
    run = solved(db_session, store_ptb_run(db_session, pair, ptb_record(
        pair, data["field_nt"], repetitions=1, noise_nt=0.0, seed=0)))
    assert run.state == "solved", run.error
    result, details = run.result, run.result.details
    library = solve_orthogonality(**data)
    assert result.value == pytest.approx(library.angle_deg, abs=1e-9)
    assert abs(result.value - PTB_TABLE18_DEG[pair]) < 0.25
    assert details["type_a"]["degrees_of_freedom"] == 1  # four combinations, three unknowns
    assert result.standard_uncertainty >= details["type_a"]["standard_uncertainty"]
    rows = rows_by_key(details["budget"]["rows"])
    assert rows["constant_X"]["source"] == "parameters"
    assert details["budget"]["inputs"][-1]["name"] == "alpha_rep"
    low, high = details["monte_carlo"]["interval_95"]
    assert low < result.value < high
    assert isinstance(details["gum_validated"], bool)


@pytest.mark.parametrize("pair", list(PTB_SEQUENCES), ids=lambda p: "".join(p))
def test_a_ptb_like_run_keeps_the_table_18_angle(db_session, pair):
    """The PTB currents and constants, the fields the corrected model gives at Table 18's
    angle (the ambient direction fitted to the printed fields) with 0.3 nT of noise per
    reading, four repetitions: the value stays the mean of the repetitions, at Table 18, and
    the Monte Carlo interval contains it."""
    from gausslab.science.orthogonality import orthogonality_fields, solve_orthogonality

    data = ptb_data(pair)
    printed = solve_orthogonality(**data)
    fields = orthogonality_fields(
        currents_a=data["currents_a"], constants_nt_per_a=data["constants_nt_per_a"],
        ambient_nt=PTB_AMBIENT_NT, angle_deg=PTB_TABLE18_DEG[pair],
        ambient_elevation_deg=printed.ambient_elevation_deg,
        ambient_azimuth_deg=printed.ambient_azimuth_deg)
    run = solved(db_session, store_ptb_run(db_session, pair, ptb_record(
        pair, fields, repetitions=4, noise_nt=0.3, seed=sum(map(ord, pair)))))
    assert run.state == "solved", run.error
    result, details = run.result, run.result.details
    assert details["n"] == 4 and details["excluded"] == []
    assert result.value == pytest.approx(np.mean(details["per_repetition_deg"]), rel=1e-15)
    assert abs(result.value - PTB_TABLE18_DEG[pair]) < 0.002
    u_a = details["type_a"]["standard_uncertainty"]
    assert u_a < result.standard_uncertainty
    assert abs(result.value - PTB_TABLE18_DEG[pair]) < 3 * result.standard_uncertainty
    assert {r["key"]: r["source"] for r in details["budget"]["rows"]}[
        f"constant_{pair[0]}"] == "parameters"
    mc = details["monte_carlo"]
    assert mc["failed_trials"] == 0
    low, high = mc["interval_95"]
    assert low < result.value < high
    assert mc["gum_validated"] is details["gum_validated"]
    assert isinstance(mc["gum_validated"], bool)
