"""End to end in a real browser: the lab's registry — a site created, surveyed and its
ambient field in force; a coil system created with the geometry its kind takes; the demo
coil system's parameter versions and its homogeneity map drawn by plotly; a run's
uncertainty budget edited before solving (a stale edit refused, Reload) and a reviewer's
new budget template version."""

import os
import re
import secrets
from datetime import UTC, datetime, timedelta

import httpx
import pytest
from playwright.sync_api import Page, expect

from gausslab.seed import DEMO_COIL_SYSTEM, DEMO_SITE
from tests.e2e.conftest import log_in


def plot_traces(plot) -> list[str]:
    """The types of the traces plotly drew in a Plot element (its `data`)."""
    return plot.evaluate("el => (el.data || []).map(trace => trace.type)")


def test_site_created_and_surveyed_shows_the_ambient_in_force(page: Page, live_server,
                                                              bearer_token):
    name = f"Hut {secrets.token_hex(3)}"
    page.goto("/sites/new")
    page.get_by_label("Name").fill(name)
    page.get_by_label("Location").fill("Niemegk, Brandenburg")
    page.get_by_label("Latitude (°)").fill("95")
    page.get_by_label("Longitude (°)").fill("12.68")
    page.get_by_role("button", name="Create site").click()
    # the server's message, next to the field it names
    expect(page.get_by_role("alert")).to_contain_text("The site was not created")
    latitude_error = page.locator("#site-latitude-error")
    expect(latitude_error).to_contain_text("90")
    expect(page.get_by_label("Latitude (°)")).to_have_attribute("aria-invalid", "true")

    page.get_by_label("Latitude (°)").fill("52.07")
    page.get_by_role("button", name="Create site").click()
    expect(page).to_have_url(re.compile(r"/sites/\d+$"))
    expect(page.get_by_role("heading", name=name, level=1)).to_be_visible()
    ambient = page.get_by_role("region", name="Ambient field in force")
    expect(ambient).to_contain_text("No survey yet")
    expect(page.get_by_text("52.07° N, 12.68° E")).to_be_visible()

    # a survey without any quantity is refused with the server's message
    measured = (datetime.now(UTC) - timedelta(hours=2)).replace(second=0, microsecond=0)
    page.get_by_label("Measured at (UTC)").fill(measured.strftime("%Y-%m-%dT%H:%M"))
    page.get_by_role("button", name="Add survey").click()
    expect(page.get_by_role("alert")).to_contain_text("at least one")

    page.get_by_label("Total field |B| (nT)").fill("49512.3")
    page.get_by_label("Inclination I (°)").fill("67.2")
    page.get_by_label("Noise peak-to-peak (nT)").fill("2.4")
    page.get_by_label("Note", exact=True).fill("from the observatory")
    page.get_by_role("button", name="Add survey").click()

    # the ambient in force is the survey's, at the UTC time entered (not the browser's zone)
    expect(ambient).to_contain_text("49512.3 nT")
    expect(ambient).to_contain_text("67.2 °")
    expect(ambient).to_contain_text("2.4 nT")
    expect(ambient).to_contain_text(measured.strftime("%Y-%m-%d %H:%M:00 UTC"))
    history = page.get_by_role("region", name="Survey history")
    expect(history.get_by_role("row", name=re.compile("from the observatory"))).to_contain_text("entered")
    chart = history.get_by_role("group", name=re.compile("Total field and noise peak-to-peak"))
    expect(chart.locator(".main-svg").first).to_be_attached()
    assert plot_traces(chart) == ["scatter", "scatter"]

    # an edit from a stale copy is refused with the server's message; Reload shows the new one
    site_id = int(page.url.rsplit("/", 1)[1])
    api = httpx.Client(base_url=live_server, headers={"Authorization": f"Bearer {bearer_token}"})
    version = api.get(f"/api/v1/sites/{site_id}").raise_for_status().json()["version"]
    api.patch(f"/api/v1/sites/{site_id}", json={"version": version, "elevation_m": 78}
              ).raise_for_status()
    edit = page.get_by_role("region", name="Edit the site")
    edit.get_by_label("Location").fill("Niemegk observatory, hut 2")
    edit.get_by_role("button", name="Save changes").click()
    alert = edit.get_by_role("alert")
    expect(alert).to_contain_text("version:")
    alert.get_by_role("button", name="Reload").click()
    expect(page.get_by_text("52.07° N, 12.68° E, 78 m")).to_be_visible()
    expect(edit.get_by_label("Location")).to_have_value("Niemegk, Brandenburg")
    edit.get_by_label("Location").fill("Niemegk observatory, hut 2")
    edit.get_by_role("button", name="Save changes").click()
    expect(page.locator("dl.facts").first).to_contain_text("Niemegk observatory, hut 2")

    # the list finds it by its location
    page.goto("/sites")
    page.get_by_label("Search").fill("Niemegk")
    row = page.get_by_role("row", name=re.compile(name))
    expect(row).to_contain_text("49512.3 nT")


def test_coil_system_created_with_the_geometry_of_its_kind(page: Page):
    name = f"Merritt {secrets.token_hex(3)}"
    page.goto("/coil-systems/new")
    page.get_by_label("Name", exact=True).fill(name)
    page.get_by_label("Kind").select_option("merritt_4")
    # a square kind takes its side, not a radius
    expect(page.get_by_label("Coil radius (m)")).to_have_count(0)
    page.get_by_label("Coil side (m)").fill("1.2")
    page.get_by_role("button", name="Remove axis 3").click()
    page.get_by_role("button", name="Remove axis 2").click()
    page.get_by_label("Axis 1: Approx. constant (nT/A)").fill("30000")
    page.get_by_label("Axis 1: Resistance (Ω)").fill("4.5")
    page.get_by_role("button", name="Create coil system").click()
    # the maximum current was left blank: the server says so, at the axis
    expect(page.get_by_role("alert")).to_contain_text("The coil system was not created")
    expect(page.get_by_label("Axis 1: Max. current (A)")).to_have_attribute("aria-invalid", "true")

    page.get_by_label("Axis 1: Max. current (A)").fill("2")
    page.get_by_role("button", name="Create coil system").click()
    expect(page).to_have_url(re.compile(r"/coil-systems/\d+$"))
    expect(page.get_by_role("heading", name=name, level=1)).to_be_visible()
    facts = page.locator("dl.facts")
    expect(facts).to_contain_text("Merritt, four square coils")
    expect(facts).to_contain_text("side 1.2 m")


def test_demo_coil_system_shows_its_parameters_and_homogeneity_map(page: Page):
    page.goto("/coil-systems")
    page.get_by_role("link", name=DEMO_COIL_SYSTEM).click()
    expect(page.get_by_role("heading", name=DEMO_COIL_SYSTEM, level=1)).to_be_visible()
    facts = page.locator("dl.facts")
    expect(facts).to_contain_text("Braunbek, four circular coils")
    expect(facts.get_by_role("link")).to_have_text(DEMO_SITE)

    expect(page.get_by_role("region", name="Parameters in force")).to_be_visible()
    expect(page.get_by_role("region", name="Parameter versions")).to_be_visible()

    region = page.get_by_role("region", name="Homogeneity map")
    plot = region.get_by_role("group", name=re.compile(r"Relative deviation in ppm .* in the xy plane"))
    expect(plot.locator(".heatmaplayer .hm").first).to_be_attached(timeout=30_000)
    assert plot_traces(plot) == ["heatmap", "contour"]
    expect(region.get_by_text(re.compile(r"Homogeneous radius \d+(\.\d)? mm"))).to_be_visible()

    page.get_by_label("Plane", exact=True).select_option("xz")
    plot = region.get_by_role("group", name=re.compile(r"in the xz plane"))
    expect(plot.locator(".heatmaplayer .hm").first).to_be_attached(timeout=30_000)

    # the start form is still there, as the run tests drive it
    expect(page.get_by_role("heading", name="Start a run")).to_be_visible()


def test_run_budget_edited_before_solving_then_fixed(page: Page, live_server, bearer_token):
    page.goto("/coil-systems")
    page.get_by_role("link", name=DEMO_COIL_SYSTEM).click()
    page.get_by_label("Axis").select_option("X")
    page.get_by_label("Current (A)").fill("0.9")
    page.get_by_label("Repetitions").fill("20")
    # long steps keep the run acquiring (unsolved) while its budget is edited
    page.get_by_label("Dwell per step (s)").fill("600")
    page.get_by_role("button", name="Start run").click()
    expect(page).to_have_url(re.compile(r"/runs/\d+$"))
    run_id = int(page.url.rsplit("/", 1)[1])

    budget = page.get_by_role("region", name="Uncertainty budget")
    expect(budget).to_contain_text("Version 1")
    expect(budget).to_contain_text("It can be edited until the run is solved.")
    budget.get_by_role("button", name="Edit the budget").click()
    budget.get_by_label(re.compile(r"^Magnetometer accuracy.*: uncertainty")).fill("0.2")
    budget.get_by_label("Why this change").fill("the spare magnetometer")
    budget.get_by_role("button", name="Save as version 2").click()
    expect(budget).to_contain_text("Version 2")
    row = budget.get_by_role("row", name=re.compile(r"^Magnetometer accuracy"))
    expect(row).to_contain_text("a = 0.2 nT, rectangular")
    expect(row).to_contain_text("entered")

    # someone else saves a version meanwhile: this edit is refused, Reload shows theirs
    budget.get_by_role("button", name="Edit the budget").click()
    api = httpx.Client(base_url=live_server, headers={"Authorization": f"Bearer {bearer_token}"})
    current = api.get(f"/api/v1/runs/{run_id}/budget").raise_for_status().json()
    api.post(f"/api/v1/runs/{run_id}/budget", json={
        "version": current["version"], "rows": current["rows"], "note": "from the API"},
    ).raise_for_status()
    budget.get_by_role("button", name="Save as version 3").click()
    alert = budget.get_by_role("alert")
    expect(alert).to_contain_text("version:")
    alert.get_by_role("button", name="Reload").click()
    expect(budget).to_contain_text("Version 3")
    expect(budget).to_contain_text("from the API")

    page.get_by_role("button", name="Abort run").click()
    expect(page.get_by_role("alert")).to_contain_text("Run aborted.", timeout=30_000)
    expect(budget.get_by_role("button", name="Edit the budget")).to_have_count(0)
    budget.get_by_text("Budget versions").click()
    expect(budget.get_by_role("row", name=re.compile(r"^2 "))).to_contain_text("the spare magnetometer")


@pytest.mark.skipif(bool(os.environ.get("GAUSSLAB_E2E_BASE_URL")),
                    reason="makes a reviewer in the test database")
def test_reviewer_saves_a_new_budget_template_version(anonymous_page: Page):
    from tests.helpers import make_user

    page = anonymous_page
    log_in(page, *make_user("reviewer"))
    expect(page.get_by_role("button", name="Log out")).to_be_visible()
    page.goto("/budget-templates")
    section = page.get_by_role("region", name="Ambient survey")
    # the newest version now (other tests of the session may have made some)
    expect(section).to_contain_text(re.compile(r"· version \d+"))
    current = int(re.search(r"· version (\d+)", section.inner_text())[1])
    section.get_by_role("button", name=re.compile("Edit the ambient survey template")).click()
    section.get_by_label("Why this change").fill("reviewed, unchanged")
    section.get_by_role("button", name=f"Save as version {current + 1}").click()
    expect(section).to_contain_text(re.compile(rf"version {current + 1}, by reviewer-"))
    section.get_by_text("Version history").click()
    expect(section.get_by_role("row", name=re.compile(rf"^{current + 1} "))).to_contain_text(
        "reviewed, unchanged")
