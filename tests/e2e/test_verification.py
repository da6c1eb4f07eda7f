"""End to end in real browsers, from approval to public verification: a short coil-constant
run is submitted (an admin who submitted it may not approve it: four eyes), returned by a
reviewer with a comment, submitted again, approved by the reviewer and issued by a signer; an
anonymous visitor verifies the certificate by number and by its downloaded PDF (a copy with
one byte changed is not ours); the signer amends it, and the visitor sees it amended with a
link to the one in force; the signer revokes that one and the visitor sees it revoked, with
the reason. The certificates portal lists both and an auditor reads the run's trail."""

import re
import time
from pathlib import Path

from playwright.sync_api import Page, expect

from tests.e2e.test_coil_constant_flow import open_demo_coil_system, start_run

REASON = "Wrong coil system serial on the certificate"


def solve_a_short_run(page: Page) -> str:
    """A 4-repetition coil-constant run on axis Y, watched to its result; its page's URL."""
    open_demo_coil_system(page)
    start_run(page, axis="Y", current_a="0.9", repetitions="4")
    expect(page).to_have_url(re.compile(r"/runs/\d+$"))
    result = page.get_by_text(re.compile(r"^Coil constant: "))
    deadline = time.monotonic() + 90
    while not result.is_visible():
        assert time.monotonic() < deadline, "no result after 90 s"
        broken = page.get_by_role("alert")
        assert not broken.is_visible(), f"the run did not succeed: {broken.inner_text()}"
        page.wait_for_timeout(250)
    return page.url


def approve_and_issue(page: Page, page_as, run_url: str) -> tuple[Page, str]:
    """Submitted, returned with a comment, submitted again, approved by a second person;
    then a signer issues the certificate: the signer's page and the number."""
    # An admin submits the technician's run, and may then not approve it: four eyes.
    admin, admin_email = page_as("admin")
    admin.goto(run_url)
    review = admin.get_by_role("region", name="Review")
    review.get_by_role("button", name="Submit for review").click()
    expect(review).to_contain_text("awaiting review")
    review.get_by_role("button", name="Approve").click()
    expect(review.get_by_role("alert")).to_contain_text("The run was not approved")
    expect(review.get_by_role("alert")).to_contain_text(f"submitted by {admin_email}")
    expect(review.get_by_role("alert")).to_contain_text("four eyes")

    # A reviewer returns it — a comment is required — and the technician submits it again.
    reviewer, _ = page_as("reviewer")
    reviewer.goto(run_url)
    decision = reviewer.get_by_role("region", name="Review")
    decision.get_by_role("button", name="Return").click()
    expect(decision.get_by_role("alert")).to_contain_text("write a comment")
    decision.get_by_label("Review comment").fill("Check the ambient drift of repetition 2")
    decision.get_by_role("button", name="Return").click()
    expect(decision).to_contain_text("the technician submits the result")
    expect(decision.get_by_role("table")).to_contain_text("returned for rework")
    page.goto(run_url)
    page.get_by_role("region", name="Review").get_by_role("button", name="Submit for review").click()
    expect(page.get_by_role("region", name="Review")).to_contain_text("awaiting review")

    reviewer.reload()
    decision.get_by_role("button", name="Approve").click()
    expect(decision).to_contain_text("Approved by a second person")
    expect(decision.get_by_role("table").get_by_role("row")).to_have_count(5)  # header + 4

    signer, _ = page_as("signer")
    signer.goto(run_url)
    certificate = signer.get_by_role("region", name="Certificate")
    certificate.get_by_role("button", name="Issue certificate").click()
    expect(certificate.get_by_role("button", name="Download certificate PDF")).to_be_visible()
    number = certificate.get_by_role("definition").first.inner_text().strip()
    assert re.fullmatch(r"GL-\d{4}-\d{6}", number), number
    return signer, number


def verify_file(visitor: Page, path: Path) -> None:
    visitor.get_by_label("Certificate file (PDF, DCC XML or JSON)").set_input_files(str(path))
    visitor.get_by_role("button", name="Verify file").click()


def test_from_approval_to_public_verification(page: Page, page_as, anonymous_page: Page, tmp_path):
    run_url = solve_a_short_run(page)
    run_id = run_url.rsplit("/", 1)[1]
    signer, number = approve_and_issue(page, page_as, run_url)
    certificate = signer.get_by_role("region", name="Certificate")
    with signer.expect_download() as download_info:
        certificate.get_by_role("button", name="Download certificate PDF").click()
    pdf = tmp_path / f"{number}.pdf"
    download_info.value.save_as(pdf)
    with signer.expect_download() as download_info:
        certificate.get_by_role("button", name="Download DCC XML").click()
    assert download_info.value.suggested_filename == f"{number}.dcc.xml"

    # An anonymous visitor: the login page links the public verification page.
    visitor = anonymous_page
    visitor.goto("/login")
    visitor.get_by_role("link", name="Verify a certificate").click()
    expect(visitor).to_have_url(re.compile(r"/verify$"))
    expect(visitor.get_by_role("heading", name="Verify a certificate", level=1)).to_be_visible()

    # By number: valid.
    visitor.get_by_label("Certificate number").fill(number)
    visitor.get_by_role("button", name="Verify number").click()
    verdict = visitor.get_by_role("status")
    expect(verdict).to_contain_text("Valid")
    expect(verdict).to_contain_text(f"Certificate {number} is valid")
    files = verdict.get_by_role("table")
    expect(files.get_by_role("row")).to_have_count(4)  # header, PDF, DCC XML, JSON
    for row in files.get_by_role("row").all()[1:]:
        expect(row).to_contain_text("verifies")

    # By the PDF as downloaded: recognised, with its SHA-256.
    verify_file(visitor, pdf)
    expect(verdict).to_contain_text(f"This file is the pdf of certificate {number}, unchanged")
    expect(verdict).to_contain_text("the PDF of this certificate, unchanged")
    uploaded = verdict.get_by_text("SHA-256 of the uploaded file").locator("code").inner_text()
    expect(files.get_by_role("row", name=re.compile(r"^PDF \(the file uploaded\)"))).to_contain_text(uploaded)

    # One byte changed: not ours.
    changed = tmp_path / "changed.pdf"
    content = bytearray(pdf.read_bytes())
    content[len(content) // 2] ^= 0x01
    changed.write_bytes(bytes(content))
    verify_file(visitor, changed)
    expect(verdict).to_contain_text("Not issued by this laboratory")
    expect(verdict).to_contain_text("A file changed by even one byte does not match")
    assert verdict.get_by_text("SHA-256 of the uploaded file").locator("code").inner_text() != uploaded

    # The signer amends it (a new certificate that names it) ...
    certificate.get_by_role("button", name="Amend certificate").click()
    form = signer.get_by_role("form", name=f"Amend certificate {number}")
    form.get_by_label("Reason for the amendment").fill("Customer's name was missing")
    form.get_by_label("Customer name").fill("Observatory Example")
    form.get_by_role("button", name="Issue the amended certificate").click()
    expect(certificate.get_by_role("definition").first).not_to_have_text(number)
    amended = certificate.get_by_role("definition").first.inner_text().strip()
    assert re.fullmatch(r"GL-\d{4}-\d{6}", amended), amended
    expect(certificate).to_contain_text(f"{number}: Customer's name was missing")

    # ... the visitor sees the old one amended, and follows the link to the one in force ...
    visitor.get_by_label("Certificate number").fill(number)
    visitor.get_by_role("button", name="Verify number").click()
    expect(verdict).to_contain_text(f"Amended, replaced by {amended}")
    verdict.get_by_role("link", name=amended).click()
    expect(visitor).to_have_url(re.compile(rf"/verify\?number={amended}$"))
    expect(verdict).to_contain_text(f"Certificate {amended} is valid")
    expect(verdict).to_contain_text(number)  # replaces

    # ... then the signer revokes the amendment in the UI ...
    certificate.get_by_role("button", name="Revoke certificate").click()
    form = signer.get_by_role("form", name=f"Revoke certificate {amended}")
    form.get_by_label("Reason for revoking").fill(REASON)
    form.get_by_role("button", name="Revoke the certificate").click()
    expect(certificate.get_by_role("definition").nth(1)).to_have_text("revoked")
    expect(certificate).to_contain_text(REASON)
    expect(certificate.get_by_role("button", name="Revoke certificate")).to_have_count(0)

    # ... and the visitor, following a link to the number, sees it revoked with the reason.
    visitor.goto(f"/verify?number={amended}")
    expect(visitor.get_by_label("Certificate number")).to_have_value(amended)
    expect(verdict).to_contain_text("Revoked")
    expect(verdict).to_contain_text(f"Certificate {amended} is revoked")
    expect(verdict).to_contain_text(REASON)

    # The certificates portal lists both, with their run.
    signer.goto("/certificates")
    signer.get_by_label("Number").fill(amended)
    row = signer.get_by_role("row", name=re.compile("^" + re.escape(amended)))
    expect(row).to_have_count(1)
    expect(row).to_contain_text("revoked")
    expect(row).to_contain_text(f"replaces {number}")
    expect(row.get_by_role("link", name=f"Run {run_id}")).to_be_visible()
    signer.get_by_label("Number").fill(number)
    expect(signer.get_by_role("row", name=re.compile("^" + re.escape(number)))).to_contain_text("amended")
    signer.get_by_label("Status").select_option("valid")
    expect(signer.get_by_role("row", name=re.compile("^" + re.escape(number)))).to_have_count(0)

    # An auditor reads the run's trail and downloads its raw record.
    auditor, _ = page_as("auditor")
    auditor.goto(run_url)
    view = auditor.get_by_role("region", name="Auditor's view")
    expect(view.get_by_role("table")).to_contain_text("state")
    with auditor.expect_download() as download_info:
        view.get_by_role("button", name="Download time record (CSV)").click()
    assert download_info.value.suggested_filename == f"run-{run_id}-record.csv"
    with auditor.expect_download() as download_info:
        view.get_by_role("button", name="Download time record (IAGA-2002)").click()
    assert download_info.value.suggested_filename == f"run-{run_id}.sec"
    expect(auditor.get_by_role("region", name="Review").get_by_role("button")).to_have_count(0)
