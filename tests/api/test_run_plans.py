"""Every procedure's sequence is drafted from its thesis template and validated before
anything is energised: a sequence that would over-range the magnetometer or exceed a coil's
current is refused with the reason, and nothing is queued."""

import pytest
from pydantic import TypeAdapter

from gausslab.runs import plans
from gausslab.runs.schemas import RunCreate

BODY = TypeAdapter(RunCreate)


@pytest.fixture(scope="module")
def demo_system(client, auth_headers, demo_data):
    systems = client.get("/api/v1/coil-systems", headers=auth_headers).json()["items"]
    return next(s for s in systems if "virtual lab" in s["name"])


def draft(db_session, demo_system, body):
    from gausslab.lab.models import CoilSystem
    from gausslab.runs.service import draft_plan

    system = db_session.get(CoilSystem, demo_system["id"])
    return draft_plan(system, BODY.validate_python({"coil_system_id": system.id, **body}))


def test_coil_constant_is_table_8_and_needs_no_procedure_field(db_session, demo_system):
    axes, plan = draft(db_session, demo_system, {"axis": "X", "current_a": 0.9, "repetitions": 3})
    assert axes == ["X"]
    assert [s.current("X") for s in plan] == [0, 0.9, -0.9] * 3 + [0]
    assert [s.repetition for s in plan] == [0, 0, 0, 1, 1, 1, 2, 2, 2, 2]


def test_orthogonality_takes_all_four_polarities_with_a_zero_after_each_sequence(
    db_session, demo_system
):
    axes, plan = draft(db_session, demo_system, {
        "procedure": "orthogonality", "axes": ["X", "Y"], "current_a": [0.5, 0.6],
        "repetitions": 2})
    assert axes == ["X", "Y"]
    combos = [(0.5, 0.6), (0.5, -0.6), (-0.5, 0.6), (-0.5, -0.6), (0.0, 0.0)]
    assert [(s.current("X"), s.current("Y")) for s in plan] == [(0.0, 0.0), *combos * 2]
    assert [s.repetition for s in plan] == [0] + [0] * 5 + [1] * 5


def test_the_thesis_table_15_currents_are_refused_on_coils_rated_lower(db_session, demo_system):
    from gausslab.errors import Invalid

    table_15 = [[-0.96, 1.2], [-0.95, 1.3], [0.8, 1.3], [0.9, -1.5]]
    with pytest.raises(Invalid, match="1.3 A on axis Y is above its maximum current"):
        # the demo coils are rated 1.2 A: the PTB currents do not fit them
        check(db_session, demo_system, {"procedure": "orthogonality", "axes": ["X", "Y"],
                                        "combinations_a": table_15, "repetitions": 1})


def check(db_session, demo_system, body):
    from gausslab.lab.models import CoilSystem
    from gausslab.runs.service import create_run

    operator = None  # validation fails before the run is made
    try:
        create_run(db_session, BODY.validate_python({"coil_system_id": demo_system["id"], **body}),
                   operator=operator, station="nowhere")
    finally:
        db_session.rollback()
        assert db_session.get(CoilSystem, demo_system["id"]) is not None


def test_magnetometer_applies_table_24_fields_through_the_coil_constants(db_session, demo_system):
    axes, plan = draft(db_session, demo_system, {"procedure": "magnetometer", "repetitions": 1})
    constants = {a["name"]: a["approx_constant_nt_per_a"] for a in demo_system["axes"]}
    assert axes == ["X", "Y", "Z"] and len(plan) == 1 + 7 + 1
    applied = [tuple(round(s.current(a) * constants[a] / 1000, 3) for a in axes)
               for s in plan[1:8]]
    assert applied == [tuple(float(f) for f in fields) for fields in plans.TABLE_24_FIELDS_UT]
    assert plan[0].is_zero and plan[-1].is_zero


def test_ambient_survey_keeps_every_coil_at_zero(db_session, demo_system):
    axes, plan = draft(db_session, demo_system, {"procedure": "ambient_survey", "repetitions": 4})
    assert axes == ["X", "Y", "Z"] and len(plan) == 4 and all(s.is_zero for s in plan)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"procedure": "orthogonality", "axes": ["X", "Y"], "current_a": [1.2, 1.2]},
         "could reach 130"),  # |46.5 + 48.1 µT/A · 1.2 A| ⊕ 50 µT ambient > 119 µT
        ({"procedure": "orthogonality", "axes": ["X", "X"], "current_a": [0.5, 0.5]},
         "two different axes are needed"),
        ({"procedure": "orthogonality", "axes": ["X", "Y"], "current_a": [0.5, 0.5],
          "combinations_a": [[0.5, 0.5]] * 3}, "either current_a"),
        ({"procedure": "orthogonality", "axes": ["X", "W"], "current_a": [0.5, 0.5]},
         "has no axis 'W'"),
        ({"procedure": "magnetometer", "field_ut": 60}, "could reach"),
        ({"procedure": "ambient_survey", "dwell_s": 10}, "dwell_s: Input should be greater"),
        ({"procedure": "tracker"}, "procedure"),
        ({"axis": "X", "current_a": 1.0, "dwell_s": 20, "dead_band_s": 20},
         "must be shorter than dwell_s"),
    ],
)
def test_a_sequence_that_cannot_run_is_refused_before_it_is_queued(
    client, auth_headers, demo_system, body, message
):
    before = client.get("/api/v1/runs", headers=auth_headers).json()["total"]
    response = client.post("/api/v1/runs", headers=auth_headers,
                           json={"coil_system_id": demo_system["id"], **body})
    assert response.status_code == 422, response.text
    assert message in response.text
    assert client.get("/api/v1/runs", headers=auth_headers).json()["total"] == before


def test_validation_names_each_bad_step_and_the_power_limit():
    limits = {"X": plans.AxisLimits("X", 46_500, 1.2, 13.3)}
    plan = plans.coil_constant(axis="X", current_a=1.0, repetitions=1)
    assert plans.validate(plan, limits) == []
    rated = {"X": plans.AxisLimits("X", 46_500, 1.2, 13.3, max_power_w=10.0)}
    problems = plans.validate(plan, rated)
    assert problems == [f"step {n}: 13.3 W in axis X is above its power limit (10 W)"
                        for n in (2, 3)]
    too_much = plans.coil_constant(axis="X", current_a=1.5, repetitions=1)
    assert "step 2: 1.5 A on axis X is above its maximum current (1.2 A)" in plans.validate(
        too_much, limits)


def test_an_axis_power_rating_refuses_the_run(client, auth_headers):
    import secrets

    created = client.post("/api/v1/coil-systems", headers=auth_headers, json={
        "name": f"power-rated {secrets.token_hex(3)}", "kind": "helmholtz",
        "axes": [{"name": "X", "orientation": "N-S", "approx_constant_nt_per_a": 46_500,
                  "resistance_ohm": 13.3, "max_current_a": 1.2, "max_power_w": 10}]})
    assert created.status_code == 201, created.text
    assert created.json()["axes"][0]["max_power_w"] == 10
    refused = client.post("/api/v1/runs", headers=auth_headers, json={
        "coil_system_id": created.json()["id"], "axis": "X", "current_a": 1.0})
    assert refused.status_code == 422
    assert "13.3 W in axis X is above its power limit (10 W)" in refused.json()["detail"]
