"""End to end in a real browser: the procedures besides a coil constant, started from the
coil system's form — an orthogonality run watched live and aborted, and one the server
refuses before anything is energised."""

import re
import time

from playwright.sync_api import Page, expect

from gausslab.seed import DEMO_COIL_SYSTEM

#: one step of the orthogonality sequence with both axes energised, as "Current step" says it
BOTH_AXES = re.compile(r"X [+−]0\.5 A, Y [+−]0\.5 A")


def open_demo_coil_system(page: Page) -> None:
    page.goto("/coil-systems")
    page.get_by_role("link", name=DEMO_COIL_SYSTEM).click()
    expect(page.get_by_role("heading", name=DEMO_COIL_SYSTEM, level=1)).to_be_visible()


def fill_orthogonality(page: Page, *, currents: tuple[str, str], repetitions: str,
                       dwell_s: str, axes: tuple[str, str] = ("X", "Y")) -> None:
    page.get_by_label("Procedure").select_option("orthogonality")
    page.get_by_label("First axis").select_option(axes[0])
    page.get_by_label("Second axis").select_option(axes[1])
    page.get_by_label(f"Current on {axes[0]} (A)", exact=True).fill(currents[0])
    page.get_by_label(f"Current on {axes[1]} (A)", exact=True).fill(currents[1])
    page.get_by_label("Repetitions").fill(repetitions)
    page.get_by_label("Dwell per step (s)").fill(dwell_s)


def test_orthogonality_run_live_then_aborted(page: Page):
    open_demo_coil_system(page)
    fill_orthogonality(page, currents=("0.5", "0.5"), repetitions="2", dwell_s="20")
    # an opening zero, then per repetition four polarity combinations and a zero
    length = page.get_by_text(re.compile(r"^11 steps, .* of recording"))
    expect(length).to_have_text("11 steps, 3 min 40 s of recording at real-time speed.")
    # The virtual lab runs 200 times faster than real time: 220 s of station time would be
    # over in about a second, before anyone could watch it or press Abort. Longer steps make
    # the same 11-step sequence last about half a minute.
    page.get_by_label("Dwell per step (s)").fill("600")
    expect(length).to_have_text("11 steps, 1 h 50 min of recording at real-time speed.")
    page.get_by_role("button", name="Start run").click()
    expect(page).to_have_url(re.compile(r"/runs/\d+$"))
    expect(page.get_by_role("heading", name=re.compile(r"Run \d+: orthogonality, axes X and Y"))
           ).to_be_visible()

    # Watch it live: the progress moves and the current step names both axes' currents.
    progress = page.get_by_role("progressbar", name="Run progress")
    step = page.get_by_label("Current step")
    progress_seen: set[int] = set()
    steps_seen: set[str] = set()
    deadline = time.monotonic() + 60
    while not (progress_seen - {0, 100} and any(BOTH_AXES.search(s) for s in steps_seen)):
        assert time.monotonic() < deadline, (
            f"not seen live within 60 s; progress {sorted(progress_seen)}, steps {steps_seen}"
        )
        broken = page.get_by_role("alert")
        assert not broken.is_visible(), f"the run did not go on: {broken.inner_text()}"
        progress_seen.add(int(progress.get_attribute("aria-valuenow")))
        if step.is_visible():
            steps_seen.add(step.inner_text())
        page.wait_for_timeout(100)
    assert any(re.search(r"Repetition [12] of 2, step", s) for s in steps_seen), steps_seen
    readings = page.get_by_role("figure", name="Time record").get_by_text(
        re.compile(r"\d+ field readings")
    )
    expect(readings).to_contain_text("axes X, Y")

    page.get_by_role("button", name="Abort run").click()
    expect(page.get_by_role("alert")).to_contain_text("Run aborted.", timeout=30_000)
    expect(page.get_by_role("alert")).to_contain_text("The data recorded so far is kept")
    expect(page.get_by_role("button", name="Abort run")).to_have_count(0)
    # the time record keeps a current trace per axis besides the field
    plot = page.get_by_role("figure", name="Time record").get_by_role(
        "group", name="Total field in nT and coil current in A against UTC time"
    )
    expect(plot).to_be_visible()
    names = plot.evaluate("el => (el.data || []).map(trace => trace.name)")
    assert names == ["Total field", "Current X", "Current Y"], names


def test_orthogonality_sequence_out_of_range_is_refused_with_the_servers_message(page: Page):
    open_demo_coil_system(page)
    # X and Z at 1.2 A add to the site's ambient vector (the demo site has the PTB preset's
    # field, inclination 67.5°): about 129 µT, above the GSM-19's 120 µT
    fill_orthogonality(page, currents=("1.2", "1.2"), repetitions="2", dwell_s="20",
                       axes=("X", "Z"))
    page.get_by_role("button", name="Start run").click()
    alert = page.get_by_role("alert")
    expect(alert).to_contain_text("The run was not started")
    expect(alert).to_contain_text("would total")
    expect(alert).to_contain_text("lower the current")
    expect(page).to_have_url(re.compile(r"/coil-systems/\d+$"))
