"""Sites and their ambient field: the registry of where coil systems stand, surveys kept as
history (the database refuses to change one), the ambient field in force combined from the
newest value of each quantity, and an ambient-survey run adding its own survey."""

import secrets
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from sqlalchemy import text
from sqlalchemy.exc import DBAPIError

from tests.helpers import bearer, make_user

NOW = datetime.now(UTC)


def site_body(**changes) -> dict:
    return {"name": f"Site {secrets.token_hex(4)}", "location": "Braunschweig, DE",
            "latitude_deg": 52.296, "longitude_deg": 10.459, "elevation_m": 80.0} | changes


def make_site(client, headers, **changes) -> dict:
    created = client.post("/api/v1/sites", json=site_body(**changes), headers=headers)
    assert created.status_code == 201, created.text
    return created.json()


def iso(t: datetime) -> str:
    return t.isoformat().replace("+00:00", "Z")


def add_survey(client, headers, site_id: int, **body) -> dict:
    response = client.post(f"/api/v1/sites/{site_id}/surveys", headers=headers,
                           json={"measured_at": iso(NOW - timedelta(days=1))} | body)
    assert response.status_code == 201, response.text
    return response.json()


def audit_of(client, headers, entity: str, entity_id: int) -> list[dict]:
    page = client.get("/api/v1/audit", headers=headers,
                      params={"entity": entity, "entity_id": entity_id})
    assert page.status_code == 200, page.text
    return page.json()["items"]


def test_create_get_list_search_and_paginate(client, auth_headers):
    tag = secrets.token_hex(4)
    first = make_site(client, auth_headers, name=f"Niemegk {tag}", location="GFZ observatory")
    second = make_site(client, auth_headers, name=f"Pruhonice {tag}", location="Czech Republic",
                       latitude_deg=None, description="square Braunbek")
    assert first["version"] == 1 and first["ambient"] is None
    assert first["latitude_deg"] == 52.296 and first["created_at"].endswith("Z")
    assert second["latitude_deg"] is None and second["description"] == "square Braunbek"

    detail = client.get(f"/api/v1/sites/{first['id']}", headers=auth_headers).json()
    assert detail == first | {"surveys": []}

    found = client.get("/api/v1/sites", params={"q": tag.upper()}, headers=auth_headers).json()
    assert [s["id"] for s in found["items"]] == [first["id"], second["id"]]  # by name
    by_location = client.get("/api/v1/sites", params={"q": "czech republic"},
                             headers=auth_headers).json()
    assert second["id"] in [s["id"] for s in by_location["items"]]
    assert first["id"] not in [s["id"] for s in by_location["items"]]
    # % and _ are characters to find, not patterns
    assert client.get("/api/v1/sites", params={"q": "%"},
                      headers=auth_headers).json()["total"] == 0
    page = client.get("/api/v1/sites", params={"q": tag, "limit": 1, "offset": 1},
                      headers=auth_headers).json()
    assert page["total"] == 2 and page["limit"] == 1 and page["offset"] == 1
    assert [s["id"] for s in page["items"]] == [second["id"]]

    [event] = audit_of(client, auth_headers, "sites", first["id"])
    assert event["action"] == "create" and event["changes"]["name"] == f"Niemegk {tag}"


def test_duplicate_name_is_409_and_unknown_site_404(client, auth_headers):
    site = make_site(client, auth_headers)
    again = client.post("/api/v1/sites", json=site_body(name=site["name"]), headers=auth_headers)
    assert again.status_code == 409 and site["name"] in again.json()["detail"]
    missing = client.get("/api/v1/sites/2147480000", headers=auth_headers)
    assert missing.status_code == 404
    assert missing.json() == {"detail": "site 2147480000 does not exist"}
    assert client.get("/api/v1/sites/2147480000/surveys",
                      headers=auth_headers).status_code == 404


@pytest.mark.parametrize(("changes", "field"), [
    ({"latitude_deg": 90.5}, "latitude_deg"),
    ({"latitude_deg": -91}, "latitude_deg"),
    ({"longitude_deg": 180.01}, "longitude_deg"),
    ({"longitude_deg": "east"}, "longitude_deg"),
    ({"name": ""}, "name"),
])
def test_bad_site_is_422_naming_the_field(client, auth_headers, changes, field):
    response = client.post("/api/v1/sites", json=site_body(**changes), headers=auth_headers)
    assert response.status_code == 422, response.text
    assert response.json()["detail"].startswith(f"{field}:")


@pytest.mark.parametrize(("body", "message"), [
    ({"magnitude_nt": 0}, "magnitude_nt: Input should be greater than 0"),
    ({"magnitude_nt": -49_000}, "magnitude_nt: Input should be greater than 0"),
    ({"magnitude_nt": 200_001}, "magnitude_nt: Input should be less than or equal to 200000"),
    ({"inclination_deg": 90.1}, "inclination_deg: Input should be less than or equal to 90"),
    ({"inclination_deg": -90.1}, "inclination_deg: Input should be greater than or equal to -90"),
    ({"declination_deg": 181}, "declination_deg: Input should be less than or equal to 180"),
    ({"noise_peak_to_peak_nt": -0.1}, "noise_peak_to_peak_nt: Input should be greater than"),
    ({"magnitude_nt": 49_000, "measured_at": "2026-01-01T10:00:00"},
     "measured_at: Input should have timezone info"),
    ({"magnitude_nt": 49_000, "measured_at": iso(NOW + timedelta(days=1))},
     "is in the future"),
    ({"note": "nothing measured"}, ("give at least one of magnitude_nt, inclination_deg, "
                                   "declination_deg, noise_peak_to_peak_nt")),
])
def test_bad_survey_is_422_saying_what_is_wrong(client, auth_headers, body, message):
    site = make_site(client, auth_headers)
    response = client.post(f"/api/v1/sites/{site['id']}/surveys", headers=auth_headers,
                           json={"measured_at": iso(NOW - timedelta(hours=1))} | body)
    assert response.status_code == 422, response.text
    assert message in response.json()["detail"]
    detail = client.get(f"/api/v1/sites/{site['id']}", headers=auth_headers).json()
    assert detail["surveys"] == []


def test_survey_history_is_newest_first_and_the_ambient_combines_the_newest_values(
    client, auth_headers
):
    site = make_site(client, auth_headers)
    old = add_survey(client, auth_headers, site["id"], measured_at=iso(NOW - timedelta(days=30)),
                     magnitude_nt=49_100.0, inclination_deg=67.4, declination_deg=2.5,
                     noise_peak_to_peak_nt=4.0, note="observatory values")
    # entered later, measured in between: history is ordered by when it was measured
    noise = add_survey(client, auth_headers, site["id"],
                       measured_at=iso(NOW - timedelta(days=2)), noise_peak_to_peak_nt=6.5)
    newest = add_survey(client, auth_headers, site["id"],
                        measured_at=iso(NOW - timedelta(days=1)), magnitude_nt=49_160.0,
                        inclination_deg=67.5)
    middle = add_survey(client, auth_headers, site["id"],
                        measured_at=iso(NOW - timedelta(days=10)), magnitude_nt=49_000.0)
    assert old["source"] == "entered" and old["run_id"] is None
    assert old["note"] == "observatory values" and old["site_id"] == site["id"]

    detail = client.get(f"/api/v1/sites/{site['id']}", headers=auth_headers).json()
    order = [newest["id"], noise["id"], middle["id"], old["id"]]
    assert [s["id"] for s in detail["surveys"]] == order
    surveys = client.get(f"/api/v1/sites/{site['id']}/surveys", headers=auth_headers).json()
    assert surveys["total"] == 4 and [s["id"] for s in surveys["items"]] == order
    # each quantity from the newest survey that has it: the declination only the old one
    assert detail["ambient"] == {
        "magnitude_nt": 49_160.0, "inclination_deg": 67.5, "declination_deg": 2.5,
        "noise_peak_to_peak_nt": 6.5, "measured_at": newest["measured_at"]}
    listed = client.get("/api/v1/sites", params={"q": site["name"]}, headers=auth_headers)
    assert listed.json()["items"][0]["ambient"] == detail["ambient"]

    [event] = audit_of(client, auth_headers, "site_surveys", newest["id"])
    assert event["action"] == "create" and event["changes"]["magnitude_nt"] == 49_160.0


def test_a_measured_at_with_an_offset_is_stored_in_utc(client, auth_headers):
    site = make_site(client, auth_headers)
    survey = add_survey(client, auth_headers, site["id"], magnitude_nt=48_500.0,
                        measured_at="2026-06-01T03:00:00+02:00")
    assert survey["measured_at"] == "2026-06-01T01:00:00Z"


def test_the_database_refuses_to_change_a_survey(client, auth_headers, db_session):
    site = make_site(client, auth_headers)
    survey = add_survey(client, auth_headers, site["id"], magnitude_nt=49_000.0)
    for statement in ("UPDATE site_surveys SET magnitude_nt = 1 WHERE id = :id",
                      "DELETE FROM site_surveys WHERE id = :id"):
        with pytest.raises(DBAPIError, match="site_surveys rows are immutable"):
            db_session.execute(text(statement), {"id": survey["id"]})
        db_session.rollback()
    assert client.get(f"/api/v1/sites/{site['id']}/surveys",
                      headers=auth_headers).json()["items"][0]["magnitude_nt"] == 49_000.0


def test_a_stale_edit_is_409_and_the_first_is_kept(client, auth_headers):
    site = make_site(client, auth_headers)
    url = f"/api/v1/sites/{site['id']}"
    other = bearer(client, *make_user("technician"))
    # Two people read version 1; the first edit wins, the second is refused, not merged.
    first = client.patch(url, headers=auth_headers,
                         json={"version": site["version"], "location": "Hall 2"})
    assert first.status_code == 200, first.text
    assert first.json()["version"] == site["version"] + 1
    second = client.patch(url, headers=other,
                          json={"version": site["version"], "location": "Hall 3",
                                "elevation_m": 81.0})
    assert second.status_code == 409
    assert second.json()["detail"].startswith(
        f"version: site {site['id']} was changed by someone else since version 1; reload it")
    now = client.get(url, headers=auth_headers).json()
    assert now["location"] == "Hall 2" and now["elevation_m"] == 80.0 and now["version"] == 2
    missing = client.patch(url, headers=auth_headers, json={"location": "Hall 4"})
    assert missing.status_code == 422 and missing.json()["detail"].startswith("version:")


def test_an_edit_is_audited_with_before_and_after(client, auth_headers):
    site = make_site(client, auth_headers)
    url = f"/api/v1/sites/{site['id']}"
    new_name = f"Renamed {secrets.token_hex(4)}"
    edited = client.patch(url, headers=auth_headers, json={
        "version": 1, "name": new_name, "latitude_deg": None, "elevation_m": 80.0})
    assert edited.status_code == 200, edited.text
    assert edited.json()["name"] == new_name and edited.json()["latitude_deg"] is None
    [update, _] = audit_of(client, auth_headers, "sites", site["id"])  # newest first
    assert update["action"] == "update"
    # only what changed (the elevation was sent unchanged)
    assert update["changes"] == {"name": {"before": site["name"], "after": new_name},
                                 "latitude_deg": {"before": 52.296, "after": None}}
    # nothing changed: no new version, no event
    same = client.patch(url, headers=auth_headers, json={"version": 2, "elevation_m": 80.0})
    assert same.status_code == 200 and same.json()["version"] == 2
    assert len(audit_of(client, auth_headers, "sites", site["id"])) == 2


@pytest.mark.parametrize(("patch", "message"), [
    ({"name": None}, "name: Value error, name cannot be null"),
    ({"location": None}, "location: Value error, location cannot be null"),
    ({"latitude_deg": 100}, "latitude_deg: Input should be less than or equal to 90"),
])
def test_bad_edit_is_422(client, auth_headers, patch, message):
    site = make_site(client, auth_headers)
    response = client.patch(f"/api/v1/sites/{site['id']}", headers=auth_headers,
                            json={"version": 1} | patch)
    assert response.status_code == 422, response.text
    assert message in response.json()["detail"]


def test_renaming_to_another_sites_name_is_409(client, auth_headers):
    taken = make_site(client, auth_headers)
    site = make_site(client, auth_headers)
    response = client.patch(f"/api/v1/sites/{site['id']}", headers=auth_headers,
                            json={"version": 1, "name": taken["name"]})
    assert response.status_code == 409 and taken["name"] in response.json()["detail"]


def test_an_auditor_reads_but_does_not_write(client, auth_headers):
    site = make_site(client, auth_headers)
    auditor = bearer(client, *make_user("auditor"))
    assert client.get(f"/api/v1/sites/{site['id']}", headers=auditor).status_code == 200
    refused = client.post(f"/api/v1/sites/{site['id']}/surveys", headers=auditor,
                          json={"measured_at": iso(NOW), "magnitude_nt": 49_000})
    assert refused.status_code == 403


def test_the_demo_site_has_the_virtual_labs_ptb_ambient(client, auth_headers, demo_data):
    from gausslab.sim.presets import get_preset

    ptb = get_preset("ptb")
    [site] = client.get("/api/v1/sites", params={"q": "Virtual lab (PTB preset)"},
                        headers=auth_headers).json()["items"]
    ambient = site["ambient"]
    assert ambient["magnitude_nt"] == ptb.ambient_magnitude_nt == 49_160.0
    assert ambient["inclination_deg"] == ptb.ambient_inclination_deg == 67.5
    assert ambient["declination_deg"] == ptb.ambient_declination_deg == 0.0
    assert ambient["noise_peak_to_peak_nt"] == ptb.ambient_peak_to_peak_nt == 4.0
    systems = client.get("/api/v1/coil-systems", params={"q": "virtual lab"},
                         headers=auth_headers).json()["items"]
    [braunbek] = [s for s in systems if s["kind"] == "braunbek"]
    assert braunbek["site_id"] == site["id"] and braunbek["site_name"] == site["name"]
    assert braunbek["geometry"] == {"radius_m": 0.5, "side_m": None, "turns": None}


# --- an ambient-survey run adds a survey ------------------------------------------------
def test_an_ambient_survey_run_at_a_site_adds_its_survey(client, auth_headers, db_session):
    from gausslab.runs import plans
    from gausslab.sim.world import AMBIENT_NT, World
    from tests.api.test_coil_systems import make_system, solve_synthetic

    site = make_site(client, auth_headers)
    add_survey(client, auth_headers, site["id"], measured_at=iso(NOW - timedelta(days=400)),
               magnitude_nt=48_000.0, inclination_deg=66.0, declination_deg=1.0)
    system = make_system(client, auth_headers, site_id=site["id"])
    world = World(seed=41, site_noise_nt=0.3)
    window_s = 300.0
    run = solve_synthetic(db_session, system, "ambient_survey", world,
                          plans.ambient_survey(axes=["X", "Y", "Z"], repetitions=4),
                          {"axes": ["X", "Y", "Z"], "dwell_s": window_s}, dwell_s=window_s,
                          gap_s=0.0)
    assert run.state == "solved", run.error
    details = run.result.details
    assert details["site_id"] == site["id"]
    assert any(f"added to the surveys of site {site['name']!r}" in n for n in details["notes"])

    surveys = client.get(f"/api/v1/sites/{site['id']}/surveys", headers=auth_headers).json()
    newest = surveys["items"][0]
    assert surveys["total"] == 2
    assert newest["source"] == "run" and newest["run_id"] == run.id
    assert newest["magnitude_nt"] == pytest.approx(details["mean_field_nt"])
    assert newest["magnitude_nt"] == pytest.approx(np.linalg.norm(AMBIENT_NT), abs=20)
    assert newest["noise_peak_to_peak_nt"] == pytest.approx(details["max_peak_to_peak_nt"])
    assert newest["inclination_deg"] is None and newest["declination_deg"] is None
    # measured at the record's middle: between its first and last step
    steps = sorted(run.steps, key=lambda s: s.index)
    middle = datetime.fromisoformat(newest["measured_at"])
    assert steps[0].started_at < middle < steps[-1].ended_at
    assert abs((middle - (steps[0].started_at + (steps[-1].ended_at - steps[0].started_at) / 2))
               .total_seconds()) < 30
    # the site's ambient: the run's magnitude and noise, the old survey's direction
    ambient = client.get(f"/api/v1/sites/{site['id']}", headers=auth_headers).json()["ambient"]
    assert ambient["magnitude_nt"] == newest["magnitude_nt"]
    assert ambient["inclination_deg"] == 66.0 and ambient["measured_at"] == newest["measured_at"]
    [event] = audit_of(client, auth_headers, "site_surveys", newest["id"])
    assert event["actor_email"] is None and event["changes"]["run_id"] == run.id


def test_an_ambient_survey_run_at_no_site_adds_no_survey(client, auth_headers, db_session):
    from gausslab.lab.models import SiteSurvey
    from gausslab.runs import plans
    from gausslab.sim.world import World
    from tests.api.test_coil_systems import make_system, solve_synthetic

    system = make_system(client, auth_headers)
    run = solve_synthetic(db_session, system, "ambient_survey", World(seed=42),
                          plans.ambient_survey(axes=["X", "Y", "Z"], repetitions=2),
                          {"axes": ["X", "Y", "Z"], "dwell_s": 120.0}, dwell_s=120.0)
    assert run.state == "solved", run.error
    assert run.result.details["site_id"] is None
    assert db_session.query(SiteSurvey).filter(SiteSurvey.run_id == run.id).count() == 0
