"""End to end in a real browser: the thesis's PTB comparison, seeded in the demo, read on the
comparisons page — E_n per axis and the overlap chart (thesis Fig. 22)."""

import re
import secrets

from playwright.sync_api import Page, expect

PTB = "PTB Braunschweig: coil constants, scalar vs NMR (thesis Table 14)"


def test_the_seeded_ptb_comparison_reads_well(page: Page):
    page.goto("/comparisons")
    page.get_by_label("Search").fill("PTB")
    page.get_by_role("link", name=PTB).click()
    expect(page).to_have_url(re.compile(r"/comparisons/\d+$"))
    expect(page.get_by_role("heading", name=PTB, level=1)).to_be_visible()

    x = page.get_by_role("region", name="X (N-S)")
    ours = x.get_by_role("row", name=re.compile(r"^Gausslab \(thesis\)"))
    # (46498.16 − 46499.14)/√(2.14² + 2.8²) at k = 2
    expect(ours.get_by_role("cell").nth(4)).to_have_text("−0.28")
    expect(ours).to_contain_text("yes")
    expect(x.get_by_role("row", name=re.compile(r"^PTB"))).to_contain_text("reference")

    chart = x.get_by_role("figure", name="Overlap chart: X (N-S)")
    expect(chart).to_be_visible()
    plot = chart.get_by_role("group", name=re.compile(r"relative to the reference"))
    expect(plot.locator(".main-svg").first).to_be_visible()
    traces = plot.evaluate("el => (el.data || []).map(t => [t.name, t.x.length])")
    assert traces == [["reference", 1], ["|E_n| ≤ 1", 1]], traces
    for axis in ("Y (E-W)", "Z (vertical)"):
        expect(page.get_by_role("figure", name=f"Overlap chart: {axis}")).to_be_visible()

    with page.expect_download() as download_info:
        page.get_by_role("button", name="Download report (PDF)").click()
    assert re.fullmatch(r"comparison-\d+\.pdf", download_info.value.suggested_filename)


def test_a_new_comparison_with_entries_typed_and_imported(page: Page, tmp_path):
    title = f"Helmholtz HC-{secrets.token_hex(3)}: our constants vs the maker's"
    page.goto("/comparisons")
    page.get_by_role("link", name="New comparison").click()
    page.get_by_label("Title").fill(title)
    page.get_by_role("button", name="Create comparison").click()
    expect(page).to_have_url(re.compile(r"/comparisons/\d+$"))
    expect(page.get_by_role("heading", name=title, level=1)).to_be_visible()
    expect(page.get_by_text("No entries yet.")).to_be_visible()

    # The reference, typed; a bad uncertainty is refused at its field, a missing value too.
    form = page.get_by_role("region", name="Add an entry")
    form.get_by_label("Measurand").fill("X")
    form.get_by_label("Laboratory").fill("Maker")
    form.get_by_label("Method", exact=True).fill("factory test")
    form.get_by_label("Value").fill("8506.0")
    form.get_by_label("Expanded uncertainty U").fill("-1")
    form.get_by_role("button", name="Add entry").click()
    expect(form.get_by_role("alert")).to_contain_text("The entry was not added")
    expect(form.get_by_label("Expanded uncertainty U")).to_have_attribute("aria-invalid", "true")
    form.get_by_label("Expanded uncertainty U").fill("2.0")
    form.get_by_label("Value").fill("")
    form.get_by_role("button", name="Add entry").click()
    expect(form.get_by_label("Value")).to_have_attribute("aria-invalid", "true")
    expect(form).to_contain_text("required (or give run_id of a solved run)")
    form.get_by_label("Value").fill("8506.0")
    form.get_by_label("Reference").check()
    form.get_by_role("button", name="Add entry").click()
    expect(form.get_by_role("status")).to_contain_text("Entry added: Maker, X")

    # Ours from a CSV file: a bad row stores nothing and is named by its line.
    upload = page.get_by_role("region", name="Import entries from CSV")
    bad = tmp_path / "bad.csv"
    bad.write_text("measurand,laboratory,method,value,expanded_uncertainty\n"
                   "X,Gausslab,scalar,8507.2,1.2\nX,Gausslab,scalar,lots,1.2\n")
    upload.get_by_label("CSV file").set_input_files(str(bad))
    upload.get_by_role("button", name="Import CSV").click()
    expect(upload.get_by_role("alert")).to_contain_text("bad.csv line 3")
    good = tmp_path / "ours.csv"
    good.write_text("measurand,laboratory,method,value,expanded_uncertainty\n"
                    "X,Gausslab,scalar,8507.2,1.2\n")
    upload.get_by_label("CSV file").set_input_files(str(good))
    upload.get_by_role("button", name="Import CSV").click()
    expect(upload.get_by_role("status")).to_contain_text("1 entry imported from ours.csv")

    x = page.get_by_role("region", name="X", exact=True)
    ours = x.get_by_role("row", name=re.compile(r"^Gausslab"))
    # (8507.2 − 8506.0)/√(1.2² + 2.0²) = 0.51
    expect(ours.get_by_role("cell").nth(4)).to_have_text("0.51")
    expect(x.get_by_role("figure", name="Overlap chart: X")).to_be_visible()
