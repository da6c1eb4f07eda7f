"""End to end in a real browser: start a coil-constant run on the virtual lab, watch it,
read the result; the technician submits it for review, a reviewer approves it and a signer
issues the certificate (each logged in through the login page in a browser of their own);
check the downloaded PDF."""

import re
import time

from playwright.sync_api import Page, expect
from pypdf import PdfReader

from gausslab.seed import DEMO_COIL_SYSTEM

EXPECTED_CONSTANT_NT_PER_A = 46498.0  # axis X of the virtual lab (PTB-like Braunbek coil)
RESULT = re.compile(
    r"Coil constant: (?P<value>[\d.]+) nT/A, u = (?P<u>[\d.]+) nT/A, "
    r"U \(k=(?P<k>[\d.]+)\) = (?P<U>[\d.]+) nT/A, n = (?P<n>\d+)"
)


def open_demo_coil_system(page: Page) -> None:
    page.goto("/coil-systems")
    page.get_by_role("link", name=DEMO_COIL_SYSTEM).click()
    expect(page.get_by_role("heading", name=DEMO_COIL_SYSTEM, level=1)).to_be_visible()


def start_run(page: Page, *, axis: str, current_a: str, repetitions: str) -> None:
    page.get_by_label("Axis").select_option(axis)
    page.get_by_label("Current (A)").fill(current_a)
    page.get_by_label("Repetitions").fill(repetitions)
    page.get_by_role("button", name="Start run").click()


def plotted_points(page: Page) -> list[int]:
    """Points per trace that plotly holds for the time record (field, current)."""
    plot = page.get_by_role("figure", name="Time record").get_by_role(
        "group", name="Total field in nT and coil current in A against UTC time"
    )
    return plot.evaluate("el => (el.data || []).map(trace => trace.x.length)")


def test_coil_constant_run_live_result_and_certificate(page: Page, page_as):
    open_demo_coil_system(page)
    expect(page.get_by_text("Maximum current of axis X: 1.2 A")).to_be_visible()
    start_run(page, axis="X", current_a="0.95", repetitions="20")
    expect(page).to_have_url(re.compile(r"/runs/\d+$"))
    expect(page.get_by_role("heading", name=re.compile(r"Run \d+: coil constant, axis X"))).to_be_visible()

    # Watch it live: the progress bar and the time record must move while it runs.
    progress = page.get_by_role("progressbar", name="Run progress")
    readings = page.get_by_role("figure", name="Time record").get_by_text(
        re.compile(r"\d+ field readings")
    )
    result = page.get_by_text(re.compile(r"^Coil constant: "))
    progress_seen: set[int] = set()
    readings_seen: set[int] = set()
    deadline = time.monotonic() + 90
    while not result.is_visible():
        assert time.monotonic() < deadline, (
            f"no result after 90 s; progress seen {sorted(progress_seen)}, "
            f"readings seen {sorted(readings_seen)}"
        )
        failed = page.get_by_role("alert")
        assert not failed.is_visible(), f"the run did not succeed: {failed.inner_text()}"
        progress_seen.add(int(progress.get_attribute("aria-valuenow")))
        readings_seen.add(int(readings.inner_text().split()[0]))
        page.wait_for_timeout(250)
    expect(progress).to_have_attribute("aria-valuenow", "100")
    assert len(progress_seen - {0, 100}) >= 1, f"progress never moved: {sorted(progress_seen)}"
    assert len(readings_seen - {0}) >= 2, f"the live plot did not grow: {sorted(readings_seen)}"
    field_points, current_points = plotted_points(page)
    assert field_points >= max(readings_seen) > 0 and current_points > 0

    match = RESULT.search(result.inner_text())
    constant = float(match["value"])
    assert abs(constant - EXPECTED_CONSTANT_NT_PER_A) / EXPECTED_CONSTANT_NT_PER_A < 0.005
    assert int(match["n"]) == 20
    assert 0 < float(match["u"]) < float(match["U"])
    # The run's budget (no instruments bound: the current sources' readback, 200 ppm
    # rectangular) dominates the type A part, so ν_eff is large and k = 2 (normal).
    k = match["k"]
    assert float(k) == 2.0
    expect(page.get_by_role("figure", name="Per-repetition coil constant")).to_be_visible()
    expect(page.get_by_role("figure", name="Residuals of the coil constant")).to_be_visible()
    expect(page.get_by_role("figure", name="Monte Carlo distribution of the coil constant")).to_contain_text(
        "95 % interval, shortest")
    run_url = page.url

    # Review, four eyes: the technician (the operator) submits the run ...
    review = page.get_by_role("region", name="Review")
    review.get_by_label("Comment for the reviewer (optional)").fill("20 repetitions, quiet ambient")
    review.get_by_role("button", name="Submit for review").click()
    expect(review).to_contain_text("awaiting review")
    expect(review.get_by_role("table")).to_contain_text("submitted for review")
    expect(page.get_by_role("region", name="Certificate")).to_contain_text("once a reviewer has approved")
    expect(page.get_by_role("button", name="Issue certificate")).to_have_count(0)

    # ... a reviewer approves it: the coil system's next parameter version ...
    reviewer, reviewer_email = page_as("reviewer")
    reviewer.goto(run_url)
    decision = reviewer.get_by_role("region", name="Review")
    decision.get_by_label("Review comment").fill("Budget and repeatability checked")
    decision.get_by_role("button", name="Approve").click()
    expect(decision).to_contain_text("Approved by a second person")
    expect(decision.get_by_role("link", name=re.compile(r"coil system parameter version \d+"))).to_be_visible()
    history = decision.get_by_role("table")
    expect(history).to_contain_text(reviewer_email)
    expect(history).to_contain_text("Budget and repeatability checked")
    expect(reviewer.get_by_role("region", name="Certificate")).to_contain_text("a signer issues")

    # ... and a signer issues the certificate, then downloads the PDF through the app (bearer
    # header, blob URL).
    signer, signer_email = page_as("signer")
    signer.goto(run_url)
    certificate = signer.get_by_role("region", name="Certificate")
    certificate.get_by_label("Customer name").fill("Observatory Example")
    certificate.get_by_label("Customer address").fill("Main Street 1\n12345 Example")
    certificate.get_by_role("button", name="Issue certificate").click()
    download_button = certificate.get_by_role("button", name="Download certificate PDF")
    expect(download_button).to_be_visible()
    number = certificate.get_by_role("definition").first.inner_text().strip()
    assert re.fullmatch(r"GL-\d{4}-\d{6}", number), number
    expect(certificate).to_contain_text("valid")
    expect(certificate).to_contain_text(signer_email)
    with signer.expect_download() as download_info:
        download_button.click()
    download = download_info.value
    assert download.suggested_filename == f"{number}.pdf"
    text = "\n".join(p.extract_text() for p in PdfReader(download.path()).pages)
    assert number in text
    # The certificate shows the digits the screen showed (one rounding rule, GUM 7.2.6).
    assert f"{match['value']} nT/A ± {match['U']} nT/A" in text
    assert f"k = {k}" in text and "normal distribution" in text
    assert "Observatory Example" in text


def test_current_above_the_axis_maximum_shows_the_servers_message(page: Page):
    open_demo_coil_system(page)
    start_run(page, axis="X", current_a="5", repetitions="20")
    expect(page.get_by_role("alert")).to_contain_text(
        "current_a: 5.0 A is above the maximum current of axis X (1.2 A)"
    )
    expect(page).to_have_url(re.compile(r"/coil-systems/\d+$"))


def test_wrong_password_is_refused_with_the_servers_message(anonymous_page: Page, demo_credentials):
    page = anonymous_page
    page.goto("/runs")  # not logged in: the login page
    expect(page).to_have_url(re.compile(r"/login$"))
    page.get_by_label("Email").fill(demo_credentials[0])
    page.get_by_label("Password").fill("not-the-password")
    page.get_by_role("button", name="Log in").click()
    expect(page.get_by_role("alert")).to_contain_text("incorrect email or password")


def test_abort_from_the_run_page(page: Page):
    open_demo_coil_system(page)
    start_run(page, axis="Y", current_a="0.9", repetitions="50")
    expect(page).to_have_url(re.compile(r"/runs/\d+$"))
    page.get_by_role("button", name="Abort run").click()
    expect(page.get_by_role("alert")).to_contain_text("Run aborted.", timeout=30_000)
    expect(page.get_by_role("alert")).to_contain_text("The data recorded so far is kept")
    expect(page.get_by_role("button", name="Abort run")).to_have_count(0)


def test_live_view_pause_and_resume(page: Page):
    open_demo_coil_system(page)
    start_run(page, axis="Y", current_a="0.9", repetitions="50")
    expect(page).to_have_url(re.compile(r"/runs/\d+$"))
    step = page.get_by_label("Current step")
    expect(step).to_contain_text(re.compile(r"Repetition \d+ of 50, step (zero|\+I|−I)"))
    expect(step).to_contain_text(re.compile(r"left"))

    page.get_by_role("button", name="Pause run").click()
    expect(page.get_by_role("status")).to_contain_text("paused", timeout=15_000)
    events = page.get_by_role("log", name="Acquisition events")
    expect(events).to_contain_text("paused by the operator")
    expect(events).to_contain_text("coils de-energised")

    page.get_by_role("button", name="Resume run").click()
    expect(events).to_contain_text("resumed by the operator", timeout=15_000)
    expect(page.get_by_role("status")).to_contain_text("running")
    page.get_by_role("button", name="Abort run").click()
    expect(page.get_by_role("alert")).to_contain_text("Run aborted.", timeout=30_000)
