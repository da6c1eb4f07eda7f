"""Coil systems as the lab keeps them: the winding's kind and geometry, the site they stand
at, edits from a stale copy refused; calibrated parameter versions approved by a second
person (entered, or from solved runs, the rest carried forward), kept as history and used
by the next solves; the homogeneity map of the winding."""

import secrets

import numpy as np
import pytest
from sqlalchemy import text
from sqlalchemy.exc import DBAPIError

from tests.helpers import bearer, make_user

#: the demo coil system's approximate constants (seed.py), nT/A
APPROX = {"X": 46_500.0, "Y": 48_140.0, "Z": 49_850.0}


def system_body(**changes) -> dict:
    return {
        "name": f"Braunbek {secrets.token_hex(4)}", "kind": "braunbek",
        "description": "tri-axial test system", "geometry": {"radius_m": 0.5},
        "axes": [{"name": a, "orientation": o, "approx_constant_nt_per_a": c,
                  "resistance_ohm": 12.0, "max_current_a": 1.2}
                 for (a, c), o in zip(APPROX.items(), ("N-S", "E-W", "vertical"))],
    } | changes


def make_system(client, headers, **changes) -> dict:
    created = client.post("/api/v1/coil-systems", json=system_body(**changes), headers=headers)
    assert created.status_code == 201, created.text
    return created.json()


def user_id(email: str) -> int:
    from sqlalchemy import select

    from gausslab.auth.models import User
    from gausslab.db import session_scope

    with session_scope() as session:
        return session.scalar(select(User.id).where(User.email == email))


def solve_synthetic(session, system: dict, procedure: str, world, plan, parameters: dict, *,
                    operator_email: str | None = None, dwell_s: float = 20.0,
                    gap_s: float = 1.0):
    """The plan carried out on the virtual lab's physics (as the station records it), stored
    as an acquired run of ``system`` and solved by the worker's solve; the run, reloaded."""
    from sqlalchemy import insert

    from gausslab.db import session_factory
    from gausslab.runs.models import Run, RunState, RunStep, Sample
    from gausslab.runs.solving import solve
    from tests.workers.test_procedure_solves import DEAD_BAND_S, carry_out

    recorded = carry_out(world, plan, dwell_s=dwell_s, gap_s=gap_s)
    operator_email = operator_email or make_user("technician")[0]
    run = Run(procedure=procedure, state=RunState.acquired, coil_system_id=system["id"],
              operator_id=user_id(operator_email), station="synthetic",
              parameters={"dwell_s": dwell_s, "dead_band_s": DEAD_BAND_S} | parameters)
    session.add(run)
    session.flush()
    session.add_all(RunStep(run_id=run.id, **step) for step in recorded.steps)
    session.execute(insert(Sample), [s | {"run_id": run.id} for s in recorded.samples])
    session.commit()
    solve(session_factory(), run.id)
    session.expire_all()
    return session.get(Run, run.id)


def coil_constant_run(session, system, *, axis="X", seed=1, **kwargs):
    from gausslab.runs import plans
    from gausslab.sim.world import World

    return solve_synthetic(session, system, "coil_constant", World(seed=seed),
                           plans.coil_constant(axis=axis, current_a=0.9, repetitions=3),
                           {"axes": [axis], "axis": axis, "current_a": 0.9}, **kwargs)


def orthogonality_run(session, system, *, seed=2, parameters=None, **kwargs):
    from gausslab.runs import plans
    from gausslab.sim.world import World

    plan = plans.orthogonality(axes=("X", "Y"),
                               combinations_a=plans.polarity_combinations((0.5, 0.5)),
                               repetitions=4)
    return solve_synthetic(session, system, "orthogonality", World(seed=seed), plan,
                           {"axes": ["X", "Y"], "current_a": [0.5, 0.5]} | (parameters or {}),
                           **kwargs)


@pytest.fixture(scope="module")
def reviewer(client) -> dict[str, str]:
    return bearer(client, *make_user("reviewer"))


def audit_of(client, headers, entity: str, entity_id: int) -> list[dict]:
    page = client.get("/api/v1/audit", headers=headers,
                      params={"entity": entity, "entity_id": entity_id})
    assert page.status_code == 200, page.text
    return page.json()["items"]


def value(v: float, u: float) -> dict:
    return {"value": v, "standard_uncertainty": u}


# --- the registry --------------------------------------------------------------------------
def test_create_with_geometry_site_and_inductance(client, auth_headers):
    from tests.api.test_sites import make_site

    site = make_site(client, auth_headers)
    body = system_body(site_id=site["id"], geometry={"radius_m": 0.5, "turns": 20})
    body["axes"][0]["inductance_h"] = 0.12
    created = client.post("/api/v1/coil-systems", json=body, headers=auth_headers)
    assert created.status_code == 201, created.text
    system = created.json()
    assert system["kind"] == "braunbek" and system["version"] == 1
    assert system["geometry"] == {"radius_m": 0.5, "side_m": None, "turns": 20.0}
    assert system["site_id"] == site["id"] and system["site_name"] == site["name"]
    assert system["current_parameters"] is None
    assert [a["inductance_h"] for a in system["axes"]] == [0.12, None, None]
    fetched = client.get(f"/api/v1/coil-systems/{system['id']}", headers=auth_headers).json()
    assert fetched == system
    [event] = audit_of(client, auth_headers, "coil_systems", system["id"])
    assert event["changes"]["geometry"] == {"radius_m": 0.5, "turns": 20.0}


@pytest.mark.parametrize(("changes", "message"), [
    ({"kind": "teapot"}, "kind: Input should be 'helmholtz', 'square_helmholtz', 'braunbek'"),
    ({"geometry": {"side_m": 1.0}}, "geometry: braunbek is circular: give radius_m, not side_m"),
    ({"geometry": {"turns": 3}}, "geometry: braunbek is circular: radius_m is required"),
    ({"kind": "merritt_4", "geometry": {"radius_m": 0.5}},
     "geometry: merritt_4 is square: give side_m, not radius_m"),
    ({"kind": "custom", "geometry": {"radius_m": 0.5}},
     "geometry: a custom coil system has no standard geometry: give null"),
    ({"geometry": {"radius_m": -0.5}}, "geometry.radius_m: Input should be greater than 0"),
    ({"geometry": {"radius_m": 0.5, "height_m": 1}}, "geometry.height_m: Extra inputs"),
    ({"site_id": 2147480000}, "site_id: site 2147480000 does not exist"),
])
def test_bad_coil_system_is_422_saying_what_is_wrong(client, auth_headers, changes, message):
    response = client.post("/api/v1/coil-systems", json=system_body(**changes),
                           headers=auth_headers)
    assert response.status_code == 422, response.text
    assert message in response.json()["detail"]


def test_a_bad_inductance_is_422(client, auth_headers):
    body = system_body()
    body["axes"][1]["inductance_h"] = 0
    response = client.post("/api/v1/coil-systems", json=body, headers=auth_headers)
    assert response.status_code == 422
    assert "axes.1.inductance_h: Input should be greater than 0" in response.json()["detail"]


def test_every_kind_with_its_geometry_and_a_system_without_one(client, auth_headers):
    from gausslab.lab.schemas import CIRCULAR_KINDS, SQUARE_KINDS, CoilSystemKind

    for kind in CoilSystemKind:
        geometry = ({"radius_m": 0.4} if kind in CIRCULAR_KINDS else
                    {"side_m": 0.8} if kind in SQUARE_KINDS else None)
        system = make_system(client, auth_headers, kind=kind.value, geometry=geometry)
        assert system["kind"] == kind.value
    bare = make_system(client, auth_headers, kind="helmholtz", geometry=None)
    assert bare["geometry"] is None


def test_search_and_paginate(client, auth_headers):
    tag = secrets.token_hex(4)
    a = make_system(client, auth_headers, name=f"A {tag}")
    b = make_system(client, auth_headers, name="B other", description=f"spare, {tag.upper()}")
    found = client.get("/api/v1/coil-systems", params={"q": tag}, headers=auth_headers).json()
    assert [s["id"] for s in found["items"]] == [a["id"], b["id"]] and found["total"] == 2
    page = client.get("/api/v1/coil-systems", params={"q": tag, "limit": 1},
                      headers=auth_headers).json()
    assert [s["id"] for s in page["items"]] == [a["id"]] and page["total"] == 2


def test_a_stale_edit_is_409_and_the_first_is_kept(client, auth_headers):
    from tests.api.test_sites import make_site

    system = make_system(client, auth_headers)
    site = make_site(client, auth_headers)
    url = f"/api/v1/coil-systems/{system['id']}"
    other = bearer(client, *make_user("technician"))
    first = client.patch(url, headers=auth_headers,
                         json={"version": 1, "site_id": site["id"], "description": "hall 1"})
    assert first.status_code == 200, first.text
    assert first.json()["version"] == 2 and first.json()["site_name"] == site["name"]
    second = client.patch(url, headers=other, json={"version": 1, "description": "hall 2",
                                                    "site_id": None})
    assert second.status_code == 409
    assert second.json()["detail"].startswith(
        f"version: coil system {system['id']} was changed by someone else since version 1")
    now = client.get(url, headers=auth_headers).json()
    assert (now["description"], now["site_id"], now["version"]) == ("hall 1", site["id"], 2)

    [update, _] = audit_of(client, auth_headers, "coil_systems", system["id"])
    assert update["action"] == "update"
    assert update["changes"] == {
        "site_id": {"before": None, "after": site["id"]},
        "description": {"before": "tri-axial test system", "after": "hall 1"}}


@pytest.mark.parametrize(("patch", "message"), [
    ({"geometry": {"side_m": 1.0}}, "geometry: braunbek is circular: give radius_m, not side_m"),
    ({"site_id": 2147480000}, "site_id: site 2147480000 does not exist"),
    ({"name": None}, "name: Value error, name cannot be null"),
    ({"kind": "maxwell"}, "kind: Extra inputs are not permitted"),
])
def test_bad_edit_is_422(client, auth_headers, patch, message):
    system = make_system(client, auth_headers)
    response = client.patch(f"/api/v1/coil-systems/{system['id']}", headers=auth_headers,
                            json={"version": 1} | patch)
    assert response.status_code == 422, response.text
    assert message in response.json()["detail"]


def test_an_edit_of_geometry_and_name(client, auth_headers):
    taken = make_system(client, auth_headers)
    system = make_system(client, auth_headers)
    url = f"/api/v1/coil-systems/{system['id']}"
    clash = client.patch(url, headers=auth_headers, json={"version": 1, "name": taken["name"]})
    assert clash.status_code == 409 and taken["name"] in clash.json()["detail"]
    edited = client.patch(url, headers=auth_headers,
                          json={"version": 1, "geometry": {"radius_m": 0.75}})
    assert edited.status_code == 200, edited.text
    assert edited.json()["geometry"]["radius_m"] == 0.75
    cleared = client.patch(url, headers=auth_headers, json={"version": 2, "geometry": None})
    assert cleared.status_code == 200 and cleared.json()["geometry"] is None
    [update, *_] = audit_of(client, auth_headers, "coil_systems", system["id"])
    assert update["changes"] == {"geometry": {"before": {"radius_m": 0.75}, "after": None}}


# --- parameter sets --------------------------------------------------------------------------
def test_parameter_sets_carry_forward_and_are_history(client, auth_headers, reviewer,
                                                      db_session):
    system = make_system(client, auth_headers)
    url = f"/api/v1/coil-systems/{system['id']}/parameter-sets"
    first = client.post(url, headers=reviewer, json={
        "constants": {"X": value(46_498.16, 0.35), "Y": value(48_143.03, 0.4),
                      "Z": value(49_848.24, 0.4)},
        "angles": {"XY": value(89.988, 0.0012)}, "note": "joint fit, thesis Table 18"})
    assert first.status_code == 201, first.text
    v1 = first.json()
    assert v1["version"] == 1 and v1["coil_system_id"] == system["id"]
    assert v1["approved_by_email"].startswith("reviewer-") and v1["source_run_ids"] == []
    assert v1["angles"] == {"XY": value(89.988, 0.0012)} and v1["covariance"] is None

    # a recalibration of one axis keeps the others
    second = client.post(url, headers=reviewer, json={
        "constants": {"Y": value(48_143.5, 0.3)}, "angles": {"XZ": value(90.01, 0.002)}})
    assert second.status_code == 201, second.text
    v2 = second.json()
    assert v2["version"] == 2
    assert v2["constants"] == v1["constants"] | {"Y": value(48_143.5, 0.3)}
    assert v2["angles"] == {"XY": value(89.988, 0.0012), "XZ": value(90.01, 0.002)}

    listed = client.get(url, headers=auth_headers).json()
    assert [p["version"] for p in listed["items"]] == [1, 2] and listed["total"] == 2
    current = client.get(f"/api/v1/coil-systems/{system['id']}",
                         headers=auth_headers).json()["current_parameters"]
    assert current == v2
    [event] = audit_of(client, auth_headers, "coil_parameter_sets", v2["id"])
    assert event["action"] == "create" and event["changes"]["based_on_version"] == 1
    assert event["changes"]["carried_forward"] == ["X", "XY", "Z"]

    for statement in ("UPDATE coil_parameter_sets SET note = 'edited' WHERE id = :id",
                      "DELETE FROM coil_parameter_sets WHERE id = :id"):
        with pytest.raises(DBAPIError, match="coil_parameter_sets rows are immutable"):
            db_session.execute(text(statement), {"id": v1["id"]})
        db_session.rollback()


def test_a_technician_may_not_approve_parameters(client, auth_headers):
    system = make_system(client, auth_headers)
    response = client.post(f"/api/v1/coil-systems/{system['id']}/parameter-sets",
                           headers=auth_headers, json={"constants": {"X": value(46_500, 1)}})
    assert response.status_code == 403


@pytest.mark.parametrize(("body", "message"), [
    ({"constants": {"W": value(46_500, 1)}},
     "constants.W: coil system {name!r} has no axis 'W' (X, Y, Z)"),
    ({"constants": {"X": value(46_500, 0)}},
     "constants.X.standard_uncertainty: Input should be greater than 0"),
    ({"constants": {"X": value(-46_500, 1)}}, "constants.X.value: Input should be greater than 0"),
    ({"angles": {"XY": value(180, 0.1)}}, "angles.XY.value: Input should be less than 180"),
    ({"angles": {"XY": value(0, 0.1)}}, "angles.XY.value: Input should be greater than 0"),
    ({"angles": {"YX": value(90, 0.1)}}, "angles.YX: write the pair 'YX' as 'XY'"),
    ({"angles": {"XW": value(90, 0.1)}},
     "angles.XW: 'XW' is not a pair of axes of coil system {name!r} (XY, XZ, YZ)"),
    ({"constants": {"X": value(46_500, 1)},
      "covariance": {"parameters": ["S_X", "alpha_XY"], "matrix": [[1.0, 0.0]]}},
     "covariance: Value error, matrix must be square 2×2"),
    ({"constants": {"X": value(46_500, 1)},
      "covariance": {"parameters": ["S_X", "S_X"], "matrix": [[1, 0], [0, 1]]}},
     "parameters must be unique"),
    ({"constants": {"X": value(46_500, 1), "Y": value(48_000, 1)},
      "covariance": {"parameters": ["S_X", "S_Y"], "matrix": [[1.0, 0.5], [0.4, 1.0]]}},
     "matrix is not symmetric: [0][1] = 0.5 but [1][0] = 0.4"),
    ({"constants": {"X": value(46_500, 1), "Y": value(48_000, 1)},
      "covariance": {"parameters": ["S_X", "S_Y"], "matrix": [[1.0, 2.0], [2.0, 1.0]]}},
     "matrix is not positive semi-definite (smallest eigenvalue -1)"),
    ({"constants": {"X": value(46_500, 1)},
      "covariance": {"parameters": ["S_X", "alpha_XY"], "matrix": [[1, 0], [0, 1e-6]]}},
     "covariance.parameters: 'alpha_XY' names no value of the set (S_X: S_<axis>"),
    ({"source_run_ids": [2147480000]}, "source_run_ids: run 2147480000 does not exist"),
])
def test_a_bad_parameter_set_is_422_saying_which(client, auth_headers, reviewer, body,
                                                 message):
    system = make_system(client, auth_headers)
    url = f"/api/v1/coil-systems/{system['id']}/parameter-sets"
    response = client.post(url, headers=reviewer, json=body)
    assert response.status_code == 422, response.text
    assert message.format(name=system["name"]) in response.json()["detail"]
    assert client.get(url, headers=auth_headers).json()["total"] == 0


def test_a_covariance_naming_the_set_is_stored(client, auth_headers, reviewer):
    system = make_system(client, auth_headers)
    covariance = {"parameters": ["S_X", "S_Y", "alpha_XY"],
                  "matrix": [[0.1225, 0.01, 0.0], [0.01, 0.16, 0.0], [0.0, 0.0, 1.44e-6]]}
    response = client.post(f"/api/v1/coil-systems/{system['id']}/parameter-sets",
                           headers=reviewer, json={
        "constants": {"X": value(46_498.16, 0.35), "Y": value(48_143.03, 0.4)},
        "angles": {"XY": value(89.988, 0.0012)}, "covariance": covariance})
    assert response.status_code == 201, response.text
    assert response.json()["covariance"] == covariance


def test_from_runs_four_eyes_and_the_solve_using_the_set(client, auth_headers, reviewer,
                                                         db_session):
    from gausslab.sim.world import TRUE_CONSTANTS_NT_PER_A

    system = make_system(client, auth_headers)
    url = f"/api/v1/coil-systems/{system['id']}/parameter-sets"
    entered = client.post(url, headers=reviewer, json={
        "constants": {a: value(c, 1.0) for a, c in APPROX.items()},
        "angles": {"YZ": value(90.003, 0.002)}})
    assert entered.status_code == 201, entered.text
    coil_x = coil_constant_run(db_session, system, axis="X")
    coil_y = coil_constant_run(db_session, system, axis="Y", seed=3)
    angle = orthogonality_run(db_session, system)
    for run in (coil_x, coil_y, angle):
        assert run.state == "solved", run.error

    response = client.post(f"{url}/from-runs", headers=reviewer,
                           json={"run_ids": [coil_x.id, coil_y.id, angle.id]})
    assert response.status_code == 201, response.text
    v2 = response.json()
    assert v2["version"] == 2 and v2["source_run_ids"] == [coil_x.id, coil_y.id, angle.id]
    assert v2["note"] == f"from runs {coil_x.id}, {coil_y.id}, {angle.id}"
    assert v2["constants"]["X"] == value(coil_x.result.value, coil_x.result.standard_uncertainty)
    assert v2["constants"]["Y"] == value(coil_y.result.value, coil_y.result.standard_uncertainty)
    assert v2["constants"]["X"]["value"] == pytest.approx(TRUE_CONSTANTS_NT_PER_A["X"], abs=0.5)
    assert v2["constants"]["Z"] == value(APPROX["Z"], 1.0)  # carried forward
    assert v2["angles"] == {"XY": value(angle.result.value, angle.result.standard_uncertainty),
                            "YZ": value(90.003, 0.002)}

    # The next solves use the set in force: its constants (with their u) and angles.
    again = orthogonality_run(db_session, system, seed=4)
    assert again.state == "solved", again.error
    coil = again.result.details["coil"]
    assert coil["constants_nt_per_a"] == {a: v2["constants"][a]["value"] for a in "XY"}
    assert coil["parameter_set_version"] == 2
    assert "coil constants of axis X, Y: from parameter set version 2" in coil["notes"]
    assert not any("approximate" in note for note in coil["notes"])
    # The run's own parameters still come first.
    given = orthogonality_run(db_session, system, seed=5,
                              parameters={"constants_nt_per_a": {"X": 46_498.0}})
    notes = given.result.details["coil"]["notes"]
    assert given.result.details["coil"]["constants_nt_per_a"]["X"] == 46_498.0
    assert "coil constants of axis Y: from parameter set version 2" in notes

    from gausslab.runs.models import Run
    from gausslab.runs.solving import coil_parameters

    used = coil_parameters(db_session.get(Run, again.id), ["X", "Y", "Z"], with_angles=True)
    assert used.angles_deg == {"XY": v2["angles"]["XY"]["value"], "XZ": 90.0, "YZ": 90.003}
    assert used.constants_u_nt_per_a == {a: v2["constants"][a]["standard_uncertainty"]
                                         for a in "XYZ"}
    assert "coil axis angles XY, YZ: from parameter set version 2" in used.notes
    assert any("XZ: taken as 90°" in note for note in used.notes)


def test_four_eyes_the_approver_did_not_operate_a_source_run(client, auth_headers,
                                                            db_session):
    admin_email, admin_password = make_user("admin")
    admin = bearer(client, admin_email, admin_password)
    system = make_system(client, auth_headers)
    url = f"/api/v1/coil-systems/{system['id']}/parameter-sets"
    own = coil_constant_run(db_session, system, operator_email=admin_email)
    other = coil_constant_run(db_session, system, axis="Y", seed=6)
    assert own.state == other.state == "solved"
    for path, body in ((f"{url}/from-runs", {"run_ids": [other.id, own.id]}),
                       (url, {"constants": {"X": value(46_498, 0.3)},
                              "source_run_ids": [own.id]})):
        refused = client.post(path, headers=admin, json=body)
        assert refused.status_code == 422, refused.text
        field = "run_ids" if path.endswith("from-runs") else "source_run_ids"
        assert refused.json()["detail"] == (
            f"{field}: run {own.id} was operated by {admin_email}; its results need a second "
            "person to approve them (four eyes)")
    allowed = client.post(f"{url}/from-runs", headers=admin, json={"run_ids": [other.id]})
    assert allowed.status_code == 201, allowed.text
    assert client.get(url, headers=auth_headers).json()["total"] == 1


def test_from_runs_refuses_runs_that_cannot_set_parameters(client, auth_headers, reviewer,
                                                          db_session):
    from gausslab.runs import plans
    from gausslab.sim.world import World

    system = make_system(client, auth_headers)
    elsewhere = make_system(client, auth_headers)
    url = f"/api/v1/coil-systems/{system['id']}/parameter-sets/from-runs"
    foreign = coil_constant_run(db_session, elsewhere)
    first = coil_constant_run(db_session, system, seed=7)
    second = coil_constant_run(db_session, system, seed=8)
    survey = solve_synthetic(db_session, system, "ambient_survey", World(seed=9),
                             plans.ambient_survey(axes=["X", "Y", "Z"], repetitions=2),
                             {"axes": ["X", "Y", "Z"], "dwell_s": 60.0}, dwell_s=60.0)
    failed = solve_synthetic(db_session, system, "coil_constant", World(seed=10),
                             plans.ambient_survey(axes=["X"], repetitions=2),  # no current
                             {"axes": ["X"], "axis": "X", "current_a": 0.9})
    assert failed.state == "failed"
    cases = [
        ([foreign.id], (f"run_ids: run {foreign.id} is of coil system {elsewhere['name']!r}, "
                       f"not {system['name']!r}")),
        ([survey.id], (f"run_ids: run {survey.id} is a ambient survey run; only coil-constant "
                      "and orthogonality results set coil parameters")),
        ([first.id, second.id], (f"run_ids: runs {first.id} and {second.id} both calibrate "
                                "axis X; name one of them")),
        ([failed.id], (f"run_ids: run {failed.id} is failed; only a solved, submitted or "
                      "approved run can set calibrated parameters")),
        ([], "run_ids: List should have at least 1 item"),
    ]
    for run_ids, message in cases:
        response = client.post(url, headers=reviewer, json={"run_ids": run_ids})
        assert response.status_code == 422, response.text
        assert message in response.json()["detail"]
    assert client.get(url.removesuffix("/from-runs"),
                      headers=auth_headers).json()["total"] == 0


# --- homogeneity map -----------------------------------------------------------------------
def test_the_homogeneity_map_of_a_braunbek_system(client, auth_headers):
    from gausslab.science import homogeneity

    system = make_system(client, auth_headers)
    response = client.get(f"/api/v1/coil-systems/{system['id']}/homogeneity-map",
                          headers=auth_headers)
    assert response.status_code == 200, response.text
    found = response.json()
    assert found["plane"] == "xy" and found["axis"] == "X"
    x, y = np.array(found["x_m"]), np.array(found["y_m"])
    ppm = np.array(found["relative_deviation_ppm"], dtype=float)
    assert len(x) == len(y) == 41 and ppm.shape == (41, 41)  # rows follow y
    assert x[0] == pytest.approx(-0.2) and x[-1] == pytest.approx(0.2)  # 0.4 × radius
    assert ppm[20, 20] == 0.0  # the centre
    # symmetric about the centre, in both directions
    np.testing.assert_allclose(ppm, ppm[::-1, :], atol=1e-6)
    np.testing.assert_allclose(ppm, ppm[:, ::-1], atol=1e-6)
    # one point against the science module: X along the winding's axis (its z), Y its x
    winding = homogeneity.braunbek(radius_m=0.5)
    i, j = 30, 25  # X = x[30], Y = y[25]
    b = homogeneity.field_nt(system=winding, points_m=[y[j], 0.0, x[i]])[2]
    b0 = homogeneity.center_field_nt_per_a(system=winding)
    assert ppm[j, i] == pytest.approx((b - b0) / b0 * 1e6, rel=1e-9)
    assert abs(ppm[j, i]) > 0.01  # off centre the field differs
    assert found["homogeneous_radius_m"] == pytest.approx(
        homogeneity.homogeneous_radius_m(system=winding, tolerance=1e-4))
    assert found["homogeneous_tolerance_ppm"] == 100.0


def test_a_map_of_another_plane_axis_and_a_square_kind(client, auth_headers):
    from gausslab.science import homogeneity

    system = make_system(client, auth_headers, kind="merritt_4", geometry={"side_m": 1.0})
    response = client.get(f"/api/v1/coil-systems/{system['id']}/homogeneity-map",
                          headers=auth_headers,
                          params={"plane": "yz", "axis": "Z", "half_size_m": 0.1, "points": 5})
    assert response.status_code == 200, response.text
    found = response.json()
    assert found["axis"] == "Z" and found["x_m"] == pytest.approx([-0.1, -0.05, 0, 0.05, 0.1])
    ppm = np.array(found["relative_deviation_ppm"])
    winding = homogeneity.merritt_4(side_m=1.0)
    # plane yz, axis Z: the winding's z is Z; y_m runs along Z, x_m along Y (its y)
    b = homogeneity.field_nt(system=winding, points_m=[0.0, 0.1, -0.05])[2]
    b0 = homogeneity.center_field_nt_per_a(system=winding)
    assert ppm[1, 4] == pytest.approx((b - b0) / b0 * 1e6, rel=1e-9)


@pytest.mark.parametrize(("params", "message"), [
    ({"points": 102}, "points: Input should be less than or equal to 101"),
    ({"points": 2}, "points: Input should be greater than or equal to 3"),
    ({"plane": "xw"}, "plane: Input should be 'xy', 'xz' or 'yz'"),
    ({"half_size_m": 0}, "half_size_m: Input should be greater than 0"),
    ({"half_size_m": 3}, "half_size_m: 3 m is more than 5 × the coil's size (0.5 m)"),
    ({"axis": "W"}, "axis: coil system {name!r} has no axis 'W' (X, Y, Z)"),
])
def test_bad_map_requests_are_422(client, auth_headers, params, message):
    system = make_system(client, auth_headers)
    response = client.get(f"/api/v1/coil-systems/{system['id']}/homogeneity-map",
                          headers=auth_headers, params=params)
    assert response.status_code == 422, response.text
    assert message.format(name=system["name"]) in response.json()["detail"]


def test_no_map_without_a_geometry(client, auth_headers):
    system = make_system(client, auth_headers, geometry=None)
    response = client.get(f"/api/v1/coil-systems/{system['id']}/homogeneity-map",
                          headers=auth_headers)
    assert response.status_code == 422
    assert response.json()["detail"].startswith(
        f"geometry: coil system {system['name']!r} has no geometry")
    custom = make_system(client, auth_headers, kind="custom", geometry=None)
    response = client.get(f"/api/v1/coil-systems/{custom['id']}/homogeneity-map",
                          headers=auth_headers)
    assert response.status_code == 422
    assert "is of kind custom: it has no standard winding" in response.json()["detail"]
    assert client.get("/api/v1/coil-systems/2147480000/homogeneity-map",
                      headers=auth_headers).status_code == 404
