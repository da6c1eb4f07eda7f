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
        # The demo system stands at the virtual lab's site (PTB: 49 160 nT, I = 67.5°, D = 0):
        # +X +Z at 1.2 A add to the ambient's north and down components, |B| = 129.0 µT.
        ({"procedure": "orthogonality", "axes": ["X", "Z"], "current_a": [1.2, 1.2]},
         "would total 129004 nT, above the magnetometer's 120000 nT less a 1000 nT margin"),
        ({"procedure": "orthogonality", "axes": ["X", "X"], "current_a": [0.5, 0.5]},
         "two different axes are needed"),
        ({"procedure": "orthogonality", "axes": ["X", "Y"], "current_a": [0.5, 0.5],
          "combinations_a": [[0.5, 0.5]] * 3}, "either current_a"),
        ({"procedure": "orthogonality", "axes": ["X", "W"], "current_a": [0.5, 0.5]},
         "has no axis 'W'"),
        # Table 24's (+, −, +) at 45 µT per axis adds to the ambient's north and down
        ({"procedure": "magnetometer", "field_ut": 45},
         ("step 5: the coil field of about 77942 nT and the site's ambient field of 49160 nT "
         "would total 119467 nT, above")),
        ({"procedure": "magnetometer", "field_ut": 60},
         "step 2: 1.29032 A on axis X is above its maximum current (1.2 A)"),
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


# --- the range check with the site's ambient vector ------------------------------------------
@pytest.mark.parametrize(("name", "orientation", "direction"), [
    ("X", "N-S", (0, 1)), ("Y", "E-W", (1, 1)), ("Z", "vertical", (2, 1)),
    ("H", "North-South", (0, 1)), ("h", "East-West", (1, 1)), ("Z", "Vertical", (2, 1)),
    ("X", "S-N", (0, -1)), ("Y", "west", (1, -1)), ("Z", "up", (2, -1)),
    ("X", "E-W", (1, 1)),  # the orientation wins over the name
    ("X", "-", (0, 1)), ("Z", "", (2, 1)),  # no orientation: by name
    ("A", "axial", None),  # neither: unknown
])
def test_axis_directions_from_orientation_or_name(name, orientation, direction):
    assert plans.axis_direction(name, orientation) == direction


PTB_VECTOR = plans.ambient_vector_nt(magnitude_nt=49_160.0, inclination_deg=67.5,
                                     declination_deg=0.0)
NED = {"X": (0, 1), "Y": (1, 1), "Z": (2, 1)}


def ned_limits(**directions) -> dict[str, plans.AxisLimits]:
    constants = {"X": 46_500.0, "Y": 48_140.0, "Z": 49_850.0}
    return {a: plans.AxisLimits(a, c, 1.2, 12.0, direction=directions.get(a, NED[a]))
            for a, c in constants.items()}


def test_a_step_that_cancels_the_ambient_field_is_refused_at_a_known_vector():
    assert PTB_VECTOR == pytest.approx((18_812.72, 0.0, 45_417.92), abs=0.01)
    plan = plans.coil_constant(axis="Z", current_a=0.9, repetitions=1)  # 0, +I, −I, 0
    # −0.9 A on Z cancels the vertical 45.4 µT: 18.8 µT remain, below 20 µT + 1 µT
    assert plans.validate(plan, ned_limits(), ambient_vector=PTB_VECTOR) == [
        ("step 3: the coil field of about 44865 nT and the site's ambient field of 49160 nT "
        "would total 18821 nT, below the magnetometer's 20000 nT plus a 1000 nT margin (the "
        "coil field cancels the ambient field); change the current or its sign")]
    # an axis pointing up cancels it with +I instead
    [problem] = plans.validate(plan, ned_limits(Z=(2, -1)), ambient_vector=PTB_VECTOR)
    assert problem.startswith("step 2: ") and "would total 18821 nT, below" in problem
    # without the vector only the upper bound can be checked: the sequence passes
    assert plans.validate(plan, ned_limits()) == []
    # an axis whose direction is unknown: the worst-direction check, as without a vector
    unknown = ned_limits(Z=None)
    assert plans.validate(plan, unknown, ambient_vector=PTB_VECTOR) == []
    high = plans.coil_constant(axis="Z", current_a=1.2, repetitions=1)
    assert "plus an ambient field of 60000 nT could reach 119820 nT" in plans.validate(
        high, unknown, ambient_vector=PTB_VECTOR, ambient_nt=60_000)[0]


def test_the_upper_bound_with_a_known_vector_depends_on_the_direction():
    along = plans.orthogonality(axes=("X", "Z"), combinations_a=[(1.2, 1.2)], repetitions=1)
    against = plans.orthogonality(axes=("X", "Z"), combinations_a=[(-1.2, -1.2)],
                                  repetitions=1)
    [problem] = plans.validate(along, ned_limits(), ambient_vector=PTB_VECTOR)
    assert problem.startswith("step 2: the coil field of about 81805 nT and the site's "
                              "ambient field of 49160 nT would total 129004 nT, above the "
                              "magnetometer's 120000 nT less a 1000 nT margin; lower the "
                              "current")
    # the same coil field against the ambient: 41.3 µT, fine (the worst case refuses it)
    assert plans.validate(against, ned_limits(), ambient_vector=PTB_VECTOR) == []
    assert "could reach 131805 nT" in plans.validate(against, ned_limits())[0]


def site_with_survey(client, headers, **survey) -> dict:
    from tests.api.test_sites import add_survey, make_site

    site = make_site(client, headers)
    add_survey(client, headers, site["id"], **survey)
    return site


def test_a_run_that_cancels_the_sites_ambient_field_is_refused(client, auth_headers):
    from tests.api.test_coil_systems import make_system

    # I = 70°: the horizontal 17.1 µT is all that is left when Z cancels the vertical 47.0 µT
    site = site_with_survey(client, auth_headers, magnitude_nt=50_000.0, inclination_deg=70.0,
                            declination_deg=-3.0)
    system = make_system(client, auth_headers, site_id=site["id"])
    before = client.get("/api/v1/runs", headers=auth_headers).json()["total"]
    refused = client.post("/api/v1/runs", headers=auth_headers, json={
        "coil_system_id": system["id"], "axis": "Z", "current_a": 0.94, "repetitions": 2})
    assert refused.status_code == 422, refused.text
    detail = refused.json()["detail"]
    assert detail.startswith("the sequence cannot run: step 3: the coil field of about "
                             "46859 nT and the site's ambient field of 50000 nT would total "
                             "17101 nT, below the magnetometer's 20000 nT plus a 1000 nT "
                             "margin")
    assert "; step 6: " in detail
    assert client.get("/api/v1/runs", headers=auth_headers).json()["total"] == before
    # the demo system at the virtual lab's PTB site: the same cancellation
    systems = client.get("/api/v1/coil-systems", params={"q": "virtual lab"},
                         headers=auth_headers).json()["items"]
    [demo] = [s for s in systems if s["kind"] == "braunbek"]
    at_ptb = client.post("/api/v1/runs", headers=auth_headers, json={
        "coil_system_id": demo["id"], "axis": "Z", "current_a": 0.9, "repetitions": 2})
    assert at_ptb.status_code == 422
    assert "step 3: the coil field of about 44865 nT and the site's ambient field of 49160 nT " \
           "would total 18821 nT, below" in at_ptb.json()["detail"]


def test_a_site_with_only_a_magnitude_uses_it_in_the_worst_direction(client, auth_headers):
    from tests.api.test_coil_systems import make_system

    site = site_with_survey(client, auth_headers, magnitude_nt=65_000.0)
    system = make_system(client, auth_headers, site_id=site["id"])
    refused = client.post("/api/v1/runs", headers=auth_headers, json={
        "coil_system_id": system["id"], "axis": "X", "current_a": 1.2, "repetitions": 2})
    assert refused.status_code == 422
    assert ("step 2: the coil field of about 55800 nT plus an ambient field of 65000 nT could "
            "reach 120800 nT, above the magnetometer's 120000 nT less a 1000 nT margin"
            ) in refused.json()["detail"]
