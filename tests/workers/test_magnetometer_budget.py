"""The magnetometer calibration evaluates the run's uncertainty budget (SCIENCE §4, §6).

Every reported quantity (sensitivities, offsets, angles between the sensor axes, Olsen's
deltas) gets a GUM budget: the type B rows of the run's budget (the coil currents, the
scalar magnetometer, the ambient, the coil constants and angles of the parameter set in
force) through finite-difference sensitivities of the eq. 33 solve over the mean sequence,
and its type A repeatability. Runs are made as in tests/workers/test_procedure_solves.py.
"""

import math

import numpy as np
import pytest

from gausslab.runs import plans
from tests.workers.test_procedure_solves import (
    APPROX_NT_PER_A,
    carry_out,
    fluxgate_world,  # noqa: F401 (a fixture)
    magnetometer_parameters,
    solved,
    store,
)


def rows_by_key(rows) -> dict[str, dict]:
    return {row["key"]: row for row in rows}


def recorded(fluxgate_world, repetitions=4):  # noqa: F811 (the fixture's value)
    world, fluxgate = fluxgate_world
    plan = plans.magnetometer(constants_nt_per_a=APPROX_NT_PER_A, repetitions=repetitions)
    return world, carry_out(world, plan, fluxgate=fluxgate)


def test_every_quantity_has_its_gum_budget(client, auth_headers, db_session,
                                           fluxgate_world):  # noqa: F811
    from gausslab.budgets.models import RunBudget
    from gausslab.science.gum import certificate_coverage_factor, welch_satterthwaite

    world, record = recorded(fluxgate_world)
    run_id = store(db_session, "magnetometer", record, magnetometer_parameters(world))
    run = solved(db_session, run_id)
    assert run.state == "solved", run.error
    result, details = run.result, run.result.details
    used = db_session.get(RunBudget, result.budget_id)
    assert (used.run_id, used.version) == (run_id, 1)
    assert client.get(f"/api/v1/runs/{run_id}",
                      headers=auth_headers).json()["result"]["budget_id"] == used.id

    quantities = details["quantities"]
    assert len(quantities) == 12  # 3 sensitivities, 3 offsets, 3 axis angles, 3 deltas
    for name, q in quantities.items():
        budget = q["budget"]
        u_a = q["type_a"]["standard_uncertainty"]
        # the value stays the mean of the repetitions; u combines type A and type B
        assert q["value"] == pytest.approx(np.mean(q["per_repetition"]), rel=1e-12)
        assert q["standard_uncertainty"] == budget["combined_standard_uncertainty"] > u_a > 0
        rows = rows_by_key(budget["rows"])
        assert list(rows) == ["current", "magnetometer", "ambient_stability", "constant_X",
                              "constant_Y", "constant_Z", "angle_XY", "angle_XZ", "angle_YZ",
                              "repeatability"]
        assert rows["repeatability"]["contribution"] == pytest.approx(u_a)
        # the rows' contributions add in quadrature to u_c, ν_eff by Welch–Satterthwaite
        contributions = np.array([r["contribution"] for r in rows.values()])
        assert math.hypot(*contributions) == pytest.approx(q["standard_uncertainty"],
                                                           rel=1e-9)
        assert sum(r["share"] for r in rows.values()) == pytest.approx(1.0)
        dof = np.array([math.inf] * (len(rows) - 1) + [q["type_a"]["degrees_of_freedom"]])
        assert q["degrees_of_freedom"] == pytest.approx(welch_satterthwaite(
            contributions=contributions, degrees_of_freedom=dof), rel=1e-9)
        assert budget["unit"] == ("1" if name.startswith("sensitivity") else
                                  "nT" if name.endswith("_nt") else "deg")
    # The headline: the sensitivity of axis U, with the full table.
    headline = quantities["sensitivity_U"]
    assert result.value == headline["value"]
    assert result.standard_uncertainty == headline["standard_uncertainty"]
    assert details["budget"]["combined_standard_uncertainty"] == result.standard_uncertainty
    assert details["type_a"] == headline["type_a"]
    coverage = certificate_coverage_factor(degrees_of_freedom=details["degrees_of_freedom"])
    assert (result.coverage_factor, details["coverage"]) == (coverage.k, coverage.basis)
    table = rows_by_key(details["budget"]["rows"])
    assert table["constant_X"]["inputs"] == ["S_X"] and table["angle_XY"]["inputs"] == ["alpha_XY"]
    assert len(table["current"]["inputs"]) == 3 * 9  # 3 coils × (7 field vectors + 2 zeros)
    assert details["budget"]["readings"]["steps"][0] == "zero before"
    inputs = {i["name"]: i for i in details["budget"]["inputs"]}
    assert inputs["S_X"]["estimate"] == details["coil"]["constants_nt_per_a"]["X"]
    assert inputs["alpha_XY"]["estimate"] == details["coil"]["angles_deg"]["XY"]
    assert inputs["alpha_XY"]["standard_uncertainty"] == 0.01  # the template's default
    assert "no Monte Carlo" in details["uncertainty_basis"]
    assert "monte_carlo" not in details
    # S_U scales as 1/S_X (the X coil's field is known through its constant) to the first
    # order: the sensitivity coefficient of the X constant says so.
    s_x = details["coil"]["constants_nt_per_a"]["X"]
    assert table["constant_X"]["sensitivity"] == pytest.approx(-result.value / s_x, rel=0.05)


def test_the_sensitivities_are_those_of_the_solve(db_session, fluxgate_world):  # noqa: F811
    """The budget's sensitivity coefficients predict what the solve gives when the coil
    parameters it is told change: the same record solved with S_X and α_XY offset."""
    world, record = recorded(fluxgate_world, repetitions=3)
    parameters = magnetometer_parameters(world)
    base = solved(db_session, store(db_session, "magnetometer", record, parameters))
    d_s, d_alpha = 0.5, 0.002  # nT/A and degrees, small against the quantities' u
    shifted = parameters | {
        "constants_nt_per_a": parameters["constants_nt_per_a"]
        | {"X": parameters["constants_nt_per_a"]["X"] + d_s},
        "angles_deg": parameters["angles_deg"] | {"XY": parameters["angles_deg"]["XY"] + d_alpha}}
    moved = solved(db_session, store(db_session, "magnetometer", record, shifted))
    assert base.state == moved.state == "solved", (base.error, moved.error)
    for name in ("sensitivity_U", "sensitivity_V", "angle_UV_deg", "offset_U_nt"):
        rows = rows_by_key(base.result.details["quantities"][name]["budget"]["rows"])
        predicted = (rows["constant_X"]["sensitivity"] * d_s
                     + rows["angle_XY"]["sensitivity"] * d_alpha)
        change = (moved.result.details["quantities"][name]["value"]
                  - base.result.details["quantities"][name]["value"])
        assert change == pytest.approx(predicted, rel=0.02, abs=1e-12), name


def test_editing_the_angle_rows_raises_the_axis_angles_u(client, auth_headers, db_session,
                                                         fluxgate_world):  # noqa: F811
    world, record = recorded(fluxgate_world, repetitions=3)
    runs = [store(db_session, "magnetometer", record, magnetometer_parameters(world))
            for _ in range(2)]
    budget = client.get(f"/api/v1/runs/{runs[1]}/budget", headers=auth_headers).json()
    rows = [row | {"standard_uncertainty": 10 * row["standard_uncertainty"]}
            if row["key"].startswith("angle_") else row for row in budget["rows"]]
    edited = client.post(f"/api/v1/runs/{runs[1]}/budget", headers=auth_headers,
                         json={"version": 1, "rows": rows})
    assert edited.status_code == 201, edited.text
    base, wide = (solved(db_session, r).result for r in runs)
    angles = ("angle_XY", "angle_XZ", "angle_YZ")
    for name in ("angle_UV_deg", "delta1_deg", "offset_U_nt", "sensitivity_U"):
        before = base.details["quantities"][name]
        after = wide.details["quantities"][name]
        assert after["value"] == before["value"]
        table = rows_by_key(before["budget"]["rows"])
        # (to 1e-6: the central differences' step scales with u, so c moves in its 8th digit)
        assert after["standard_uncertainty"] ** 2 == pytest.approx(
            before["standard_uncertainty"] ** 2
            + 99 * sum(table[k]["contribution"] ** 2 for k in angles), rel=1e-6), name
    # α_XY is what the angle between U and V rests on: it now dominates that budget
    uv = rows_by_key(wide.details["quantities"]["angle_UV_deg"]["budget"]["rows"])
    assert uv["angle_XY"]["share"] > 0.5
    assert wide.details["quantities"]["angle_UV_deg"]["standard_uncertainty"] > \
        3 * base.details["quantities"]["angle_UV_deg"]["standard_uncertainty"]
