"""Inter-laboratory comparisons: E_n per measurand against hand-computed values, the
thesis's comparisons seeded in the demo, entry and CSV import rules, and the PDF report."""

import io
import math
import secrets

import pytest
from pypdf import PdfReader

PTB_TITLE = "PTB Braunschweig: coil constants, scalar vs NMR (thesis Table 14)"


def by_measurand(detail: dict) -> dict[str, dict]:
    return {m["measurand"]: m for m in detail["measurands"]}


def seeded(client, headers, title: str) -> dict:
    page = client.get("/api/v1/comparisons", params={"q": title[:20]}, headers=headers).json()
    summary = next(c for c in page["items"] if c["title"] == title)
    return client.get(f"/api/v1/comparisons/{summary['id']}", headers=headers).json()


def new_comparison(client, headers, **changes) -> dict:
    body = {"title": f"Round robin {secrets.token_hex(4)}", "quantity": "coil constant",
            "unit": "nT/A"} | changes
    created = client.post("/api/v1/comparisons", json=body, headers=headers)
    assert created.status_code == 201, created.text
    return created.json()


def test_the_demo_shows_the_ptb_comparison_with_its_en(client, auth_headers, demo_data):
    detail = seeded(client, auth_headers, PTB_TITLE)
    x = by_measurand(detail)["X (N-S)"]
    assert x["reference"]["laboratory"] == "PTB"
    assert x["reference_expanded_uncertainty_k2"] == pytest.approx(2.8)
    [ours] = x["outcomes"]
    assert ours["expanded_uncertainty_k2"] == pytest.approx(2.14)
    # by hand: (46498.16 − 46499.14)/√(2.14² + 2.8²) = −0.27808
    assert ours["normalised_error"] == pytest.approx(-0.27808, abs=5e-6)
    assert ours["difference"] == pytest.approx(-0.98, abs=1e-9)
    assert ours["relative_difference_ppm"] == pytest.approx(-0.98 / 46499.14 * 1e6, rel=1e-9)
    assert ours["satisfactory"] and ours["bands_overlap"]
    z = by_measurand(detail)["Z (vertical)"]["outcomes"][0]
    assert z["normalised_error"] == pytest.approx(0.03 / math.hypot(2.56, 3.0), abs=1e-9)


def test_niemegk_angle_comparison_is_seeded(client, auth_headers, demo_data):
    detail = seeded(client, auth_headers, "GFZ Niemegk: orthogonality X-Y, scalar vs theodolite "
                    "(thesis Tables 21 and 23)")
    [ours] = by_measurand(detail)["X-Y"]["outcomes"]
    assert ours["normalised_error"] == pytest.approx(-0.01 / math.hypot(0.08, 0.1), abs=1e-9)


def test_entries_are_checked(client, auth_headers):
    comparison = new_comparison(client, auth_headers)
    url = f"/api/v1/comparisons/{comparison['id']}/entries"
    reference = {"measurand": "X", "laboratory": "PTB", "method": "NMR", "value": 100.0,
                 "expanded_uncertainty": 0.2, "is_reference": True}
    assert client.post(url, json=reference, headers=auth_headers).status_code == 201
    second = client.post(url, json=reference, headers=auth_headers)
    assert second.status_code == 422
    assert "already has a reference" in second.json()["detail"]
    missing = client.post(url, json={"measurand": "X", "laboratory": "B", "method": "m"},
                          headers=auth_headers)
    assert missing.status_code == 422 and "value" in missing.json()["detail"]
    negative = client.post(url, json=reference | {"is_reference": False,
                                                  "expanded_uncertainty": -1},
                           headers=auth_headers)
    assert negative.status_code == 422
    assert negative.json()["errors"][0]["loc"][-1] == "expanded_uncertainty"
    nan = client.post(url, content=b'{"measurand": "X", "laboratory": "B", "method": "m", '
                      b'"value": NaN, "expanded_uncertainty": 1}',
                      headers=auth_headers | {"Content-Type": "application/json"})
    assert nan.status_code == 422
    other = client.post(url, json={"measurand": "X", "laboratory": "Lab B", "method": "scalar",
                                   "value": 100.3, "expanded_uncertainty": 0.1,
                                   "coverage_factor": 1}, headers=auth_headers)
    assert other.status_code == 201
    detail = client.get(f"/api/v1/comparisons/{comparison['id']}", headers=auth_headers).json()
    [outcome] = by_measurand(detail)["X"]["outcomes"]
    assert outcome["normalised_error"] == pytest.approx(0.3 / math.hypot(0.2, 0.2), rel=1e-9)
    assert not outcome["satisfactory"]


def test_a_csv_import_stores_all_rows_or_none(client, auth_headers):
    comparison = new_comparison(client, auth_headers)
    url = f"/api/v1/comparisons/{comparison['id']}/import"
    good = ("measurand,laboratory,method,value,expanded_uncertainty,coverage_factor,"
            "is_reference\nY,PTB,NMR,48143.59,1.5,1,true\nY,Lab B,scalar,48143.03,1.15,1,\n")
    bad = good + "Y,Lab C,scalar,not-a-number,1.0,1,\n"
    refused = client.post(url, files={"file": ("lab-c.csv", io.BytesIO(bad.encode()))},
                          headers=auth_headers)
    assert refused.status_code == 422
    assert "lab-c.csv line 4" in refused.json()["detail"]
    detail = client.get(f"/api/v1/comparisons/{comparison['id']}", headers=auth_headers).json()
    assert detail["entries"] == []  # nothing from the bad file is kept
    done = client.post(url, files={"file": ("ptb.csv", io.BytesIO(good.encode()))},
                       headers=auth_headers)
    assert done.status_code == 201, done.text
    [outcome] = by_measurand(done.json())["Y"]["outcomes"]
    assert outcome["normalised_error"] == pytest.approx(-0.56 / math.hypot(2.3, 3.0), rel=1e-6)
    header = client.post(url, files={"file": ("x.csv", io.BytesIO(b"lab,value\nA,1\n"))},
                         headers=auth_headers)
    assert header.status_code == 422 and "measurand" in header.json()["detail"]


def test_the_report_is_a_pdf_with_the_en_table(client, auth_headers, demo_data):
    detail = seeded(client, auth_headers, PTB_TITLE)
    response = client.get(f"/api/v1/comparisons/{detail['id']}/report.pdf",
                          headers=auth_headers)
    assert response.status_code == 200
    assert response.headers["content-type"] == "application/pdf"
    reader = PdfReader(io.BytesIO(response.content))
    text = "\n".join(page.extract_text() for page in reader.pages)
    assert "PTB Braunschweig" in text and "X (N-S)" in text and "Z (vertical)" in text
    assert "-0.28" in text  # E_n of axis X
    assert "satisfactory" in text and "NOT satisfactory" not in text
    assert 1 <= len(reader.pages) <= 3


def test_a_comparison_title_is_unique_and_lists_search(client, auth_headers):
    comparison = new_comparison(client, auth_headers)
    again = client.post("/api/v1/comparisons", json={"title": comparison["title"],
                                                     "quantity": "q", "unit": "nT/A"},
                        headers=auth_headers)
    assert again.status_code == 409
    found = client.get("/api/v1/comparisons", params={"q": comparison["title"]},
                       headers=auth_headers).json()
    assert [c["id"] for c in found["items"]] == [comparison["id"]]
