"""End to end in a real browser: the instrument register — an instrument added with its
accuracy, a certificate received entered (a bad due date refused at its field) with its PDF
attached and downloaded again, its history in the audit trail; and the dashboard warning of
instruments overdue and due soon."""

import csv
import io
import re
import secrets
from datetime import UTC, date, datetime, timedelta

from playwright.sync_api import Page, expect

from gausslab.seed import DEMO_COIL_SYSTEM

#: a small document that the server takes as a PDF (it starts with %PDF-)
PDF = b"%PDF-1.4\n1 0 obj << /Type /Catalog >> endobj\ntrailer << /Root 1 0 R >>\n%%EOF\n"


def utc_today() -> date:
    return datetime.now(UTC).date()


def unique(prefix: str) -> str:
    return f"{prefix}-{secrets.token_hex(3).upper()}"


def create_instrument_through_the_form(page: Page, *, serial: str) -> None:
    page.goto("/instruments/new")
    expect(page.get_by_role("heading", name="Add an instrument", level=1)).to_be_visible()
    page.get_by_label("Kind").select_option("voltmeter")
    page.get_by_label("Make").fill("Keysight")
    page.get_by_label("Model").fill("34465A")
    page.get_by_label("Serial number").fill(serial)
    page.get_by_label("Calibration interval (days)").fill("365")
    page.get_by_role("radio", name="Network (URL)").check()
    page.get_by_label("URL", exact=True).fill("socket://10.0.0.5:5025")
    # the data sheet's 1-year DC accuracy on the 10 V range: ±(30 ppm of reading + 5 ppm of range)
    page.get_by_role("button", name="Add a term: ppm of reading").click()
    page.get_by_label("Term 1, ppm").fill("30")
    page.get_by_role("button", name="Add a term: ppm of range").click()
    page.get_by_label("Term 2, ppm").fill("5")
    page.get_by_label("Term 2, range").fill("10")
    page.get_by_label("Term 2, unit").fill("V")
    page.get_by_label("Term 2, note").fill("1 year, 23 °C ± 5 °C")
    page.get_by_role("button", name="Add instrument").click()


def test_add_an_instrument_with_its_certificate_and_document(page: Page):
    serial = unique("MY")
    label = f"Keysight 34465A {serial}"
    create_instrument_through_the_form(page, serial=serial)
    expect(page).to_have_url(re.compile(r"/instruments/\d+$"))
    expect(page.get_by_role("heading", name=label, level=1)).to_be_visible()

    # open it from the register, found by its serial
    page.goto("/instruments")
    page.get_by_role("searchbox", name="Search").fill(serial)
    expect(page).to_have_url(re.compile(rf"q={serial}"))
    rows = page.get_by_role("table", name="Instruments").get_by_role("row")
    expect(rows).to_have_count(2)  # the header and the one instrument
    page.get_by_role("link", name=label).click()
    expect(page.get_by_role("heading", name=label, level=1)).to_be_visible()
    expect(page.get_by_text("socket://10.0.0.5:5025")).to_be_visible()
    accuracy = page.get_by_role("region", name="Accuracy specification")
    expect(accuracy.get_by_role("cell", name="±30 ppm of reading")).to_be_visible()
    expect(accuracy.get_by_role("cell", name="±5 ppm of the 10 V range")).to_be_visible()
    expect(accuracy.get_by_role("cell", name="1 year, 23 °C ± 5 °C")).to_be_visible()
    expect(page.get_by_text("No due date", exact=True)).to_be_visible()

    form = page.get_by_role("form", name="Add a certificate received")
    calibrated = utc_today() - timedelta(days=10)
    number = unique("PTB-2026")
    form.get_by_label("Issuer").fill("PTB")
    form.get_by_label("Certificate number").fill(number)
    form.get_by_label("Calibration date").fill(calibrated.isoformat())
    form.get_by_label("Value 1, quantity").fill("DC voltage 10 V")
    form.get_by_label("Value 1, value").fill("10.000012")
    form.get_by_label("Value 1, unit").fill("V")
    form.get_by_label("Value 1, expanded uncertainty U").fill("0.000004")

    # a due date before the calibration date: the server's message is shown at the field
    due_field = form.get_by_label("Due date (optional)")
    due_field.fill((calibrated - timedelta(days=1)).isoformat())
    form.get_by_role("button", name="Add certificate").click()
    expect(due_field).to_have_attribute("aria-invalid", "true")
    expect(due_field).to_have_accessible_description(
        re.compile(rf"must be after calibration_date \({calibrated.isoformat()}\)"))
    expect(form.get_by_role("alert")).to_contain_text("The certificate was not added")

    # without a due date the server derives it: calibration date + the 365-day interval
    due = calibrated + timedelta(days=365)
    due_field.fill("")
    expect(form.get_by_text(f"Blank: the calibration date + 365 days ({due.isoformat()}).")
           ).to_be_visible()
    form.get_by_role("button", name="Add certificate").click()
    expect(form.get_by_role("status")).to_have_text(
        f"Certificate {number} added; the instrument is due on {due.isoformat()}.")
    certificates = page.get_by_role("table", name=re.compile("Calibration certificates received"))
    row = certificates.get_by_role("row", name=re.compile(re.escape(number)))
    expect(row.get_by_role("cell").nth(2)).to_have_text(due.isoformat())
    expect(row).to_contain_text("DC voltage 10 V: 10.000012 V, U = 0.000004 V (k = 2)")
    expect(page.get_by_text(re.compile(rf"^{due.isoformat()}\s*\(in 355 days\)"))).to_be_visible()
    expect(page.get_by_text("In calibration", exact=True)).to_be_visible()

    # attach the document received, then download it again: the same bytes
    row.get_by_label(f"Document of certificate {number} (PDF or XML)").set_input_files(
        files=[{"name": f"{number}.pdf", "mimeType": "application/pdf", "buffer": PDF}])
    row.get_by_role("button", name="Attach file").click()
    download_button = row.get_by_role("button", name=f"Download {number}.pdf")
    expect(download_button).to_be_visible()
    expect(row.get_by_role("button", name="Attach file")).to_have_count(0)
    with page.expect_download() as info:
        download_button.click()
    download = info.value
    assert download.suggested_filename == f"{number}.pdf"
    with open(download.path(), "rb") as f:
        assert f.read() == PDF

    # its history: the creation and the certificate received, and the same as CSV
    page.get_by_role("link", name="History of this instrument (audit trail)").click()
    expect(page.get_by_role("heading", name="Audit trail", level=1)).to_be_visible()
    expect(page.get_by_label("Record type")).to_have_value("instruments")
    events = page.get_by_role("table", name="Audit events, newest first")
    expect(events.get_by_role("cell", name="create", exact=True)).to_have_count(1)
    expect(events).to_contain_text(serial)
    with page.expect_download() as info:
        page.get_by_role("button", name="Download CSV").click()
    assert info.value.suggested_filename == "audit.csv"
    with open(info.value.path(), encoding="utf-8") as f:
        rows_csv = list(csv.DictReader(io.StringIO(f.read())))
    assert rows_csv and {r["entity"] for r in rows_csv} == {"instruments"}
    assert any(r["action"] == "create" and serial in r["changes"] for r in rows_csv), rows_csv


def test_dashboard_warns_of_instruments_overdue_and_due_soon(page: Page, bearer_token: str):
    today = utc_today()
    headers = {"Authorization": f"Bearer {bearer_token}"}
    made = {}
    for name, due in (("overdue", today - timedelta(days=1)), ("soon", today + timedelta(days=10))):
        serial = unique(f"DASH-{name}")
        response = page.request.post("/api/v1/instruments", headers=headers, data={
            "kind": "fluxgate", "make": "Bartington", "model": "Mag-03", "serial": serial,
            "calibration_interval_days": 365, "calibration_due": due.isoformat()})
        assert response.status == 201, response.text()
        made[name] = (response.json()["id"], f"Bartington Mag-03 {serial}", due)

    page.goto("/")
    expect(page.get_by_role("heading", name="Dashboard", level=1)).to_be_visible()
    overdue_id, overdue_label, overdue_due = made["overdue"]
    soon_id, soon_label, soon_due = made["soon"]

    alert = page.get_by_role("alert").filter(has=page.get_by_role("heading", name=re.compile("^Overdue")))
    expect(alert.get_by_role("link", name=overdue_label)).to_be_visible()
    expect(alert.get_by_role("listitem").filter(has_text=overdue_label)).to_contain_text(
        f"due {overdue_due.isoformat()} (1 day overdue)")
    expect(alert.get_by_role("link", name=soon_label)).to_have_count(0)

    due_soon = page.get_by_role("region", name=re.compile(r"^Due within 30 days"))
    expect(due_soon.get_by_role("listitem").filter(has_text=soon_label)).to_contain_text(
        f"due {soon_due.isoformat()} (in 10 days)")
    expect(due_soon.get_by_role("link", name=overdue_label)).to_have_count(0)

    alert.get_by_role("link", name=overdue_label).click()
    expect(page).to_have_url(re.compile(rf"/instruments/{overdue_id}$"))
    expect(page.get_by_role("heading", name=overdue_label, level=1)).to_be_visible()
    expect(page.get_by_text("Overdue by 1 day", exact=True)).to_be_visible()

    # the register's calibration filter finds the same two
    page.goto("/instruments")
    page.get_by_label("Calibration").select_option("due_soon")
    expect(page).to_have_url(re.compile(r"calibration_state=due_soon"))
    expect(page.get_by_role("link", name=soon_label)).to_be_visible()
    expect(page.get_by_role("link", name=overdue_label)).to_have_count(0)
    page.get_by_role("link", name="Dashboard").click()
    due_soon.get_by_role("link", name=soon_label).click()
    expect(page).to_have_url(re.compile(rf"/instruments/{soon_id}$"))
    expect(page.get_by_text("Due in 10 days", exact=True)).to_be_visible()


def test_a_stale_edit_is_refused_and_reload_shows_the_instrument_as_it_is(page: Page,
                                                                          bearer_token: str):
    headers = {"Authorization": f"Bearer {bearer_token}"}
    serial = unique("EDIT")
    created = page.request.post("/api/v1/instruments", headers=headers, data={
        "kind": "shunt", "make": "Fluke", "model": "A40B", "serial": serial,
        "calibration_interval_days": 365})
    assert created.status == 201, created.text()
    instrument = created.json()
    page.goto(f"/instruments/{instrument['id']}")
    expect(page.get_by_role("heading", name=f"Fluke A40B {serial}", level=1)).to_be_visible()
    edit = page.get_by_role("region", name="Status and calibration interval")
    expect(edit.get_by_label("Calibration interval (days)")).to_have_value("365")

    # someone else changes the interval after the page read the instrument
    changed = page.request.patch(f"/api/v1/instruments/{instrument['id']}", headers=headers,
                                 data={"version": instrument["version"],
                                       "calibration_interval_days": 180})
    assert changed.status == 200, changed.text()

    edit.get_by_label("Status").select_option("sent_for_calibration")
    edit.get_by_role("button", name="Save").click()
    alert = edit.get_by_role("alert")
    expect(alert).to_contain_text(f"Not saved: version: instrument {instrument['id']} was changed")
    alert.get_by_role("button", name="Reload").click()
    expect(alert).to_have_count(0)
    expect(edit.get_by_label("Calibration interval (days)")).to_have_value("180")
    expect(edit.get_by_label("Status")).to_have_value("active")

    edit.get_by_label("Status").select_option("sent_for_calibration")
    edit.get_by_role("button", name="Save").click()
    expect(edit.get_by_role("status")).to_have_text("Saved.")
    expect(page.get_by_text("Not active (sent for calibration)", exact=True)).to_be_visible()


def test_a_write_is_committed_before_its_response(page: Page, bearer_token: str):
    """The browser reads what it wrote at once (the list refreshed after a save, the page
    opened after a create): the session commits before the response is sent, not after."""
    headers = {"Authorization": f"Bearer {bearer_token}"}
    for _ in range(20):
        created = page.request.post("/api/v1/instruments", headers=headers, data={
            "kind": "imu", "make": "Xsens", "model": "MTi-3", "serial": unique("IMU")})
        assert created.status == 201, created.text()
        read = page.request.get(f"/api/v1/instruments/{created.json()['id']}", headers=headers)
        assert read.status == 200, f"read right after the create: {read.status} {read.text()}"


def test_a_run_records_the_instruments_it_was_measured_with(page: Page, bearer_token: str):
    """The start form offers the instruments in calibration (an overdue one is shown but
    cannot be chosen); the run page lists those chosen with their certificates in force."""
    headers = {"Authorization": f"Bearer {bearer_token}"}
    serial = unique("PICK-overdue")
    overdue = page.request.post("/api/v1/instruments", headers=headers, data={
        "kind": "voltmeter", "make": "Keysight", "model": "3458A", "serial": serial,
        "calibration_interval_days": 365,
        "calibration_due": (utc_today() - timedelta(days=3)).isoformat()})
    assert overdue.status == 201, overdue.text()

    page.goto("/coil-systems")
    page.get_by_role("link", name=DEMO_COIL_SYSTEM).click()
    picker = page.get_by_role("group", name="Instruments used")
    expect(picker.get_by_label(f"Keysight 3458A {serial} (voltmeter)")).to_be_disabled()
    for label in ("GEM Systems GSM-19 SIM-19001", "Agilent 34401A SIM-34401-1",
                  "Fluke 742A-1 SIM-742A-1"):
        picker.get_by_label(re.compile(re.escape(label))).check()
    page.get_by_label("Axis").select_option("X")
    page.get_by_label("Current (A)").fill("0.5")
    page.get_by_label("Repetitions").fill("2")
    page.get_by_role("button", name="Start run").click()
    expect(page).to_have_url(re.compile(r"/runs/\d+$"))

    used = page.get_by_role("region", name="Instruments used")
    rows = used.get_by_role("row")
    expect(rows).to_have_count(4)  # the header and three instruments
    expect(used.get_by_role("row", name=re.compile("GSM-19 SIM-19001"))).to_contain_text(
        "DEMO-SIM-19001-001")
    expect(used.get_by_role("row", name=re.compile("742A-1 SIM-742A-1"))).to_contain_text(
        "DEMO-742A-1-001")
    page.get_by_role("button", name="Abort run").click()
