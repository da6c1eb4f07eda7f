"""The DCC rendering is valid against PTB's schema (offline), states the same digits as the
PDF, and carries an amendment as DCC expects it."""

import xml.etree.ElementTree as ET
from dataclasses import replace
from datetime import UTC, datetime

import pytest

from gausslab.certificates.dcc import DCC, SI, dcc_problems, render_dcc
from gausslab.certificates.document import (
    RESULTS_RELATE_ONLY,
    CertificateDocument,
    Condition,
    Party,
    ReportedResult,
    Standard,
)

NS = {"dcc": DCC, "si": SI}

DOCUMENT = CertificateDocument(
    number="GL-2026-000042",
    laboratory=Party("Gausslab Magnetic Calibration Laboratory", ("Lab street 1", "Praha"), "CZ"),
    customer=Party("Geophysical Institute", ("Observatory road 3",)),
    item="Coil system 'Braunbek B1', axis X (N-S)",
    item_identification="B1-X",
    item_manufacturer="Braunbek Coils",
    method="Scalar calibration of the coil constant with an Overhauser magnetometer",
    method_reference="thesis eq. 20",
    performed_from=datetime(2026, 12, 1, 8, tzinfo=UTC),
    performed_to=datetime(2026, 12, 2, 9, tzinfo=UTC),
    issued_at=datetime(2026, 12, 3, 10, tzinfo=UTC),
    authorised_by="Signer <signer@example.org>",
    authorised_role="signer",
    results=(ReportedResult("Coil constant", 46498.0654, "nT/A", r"\nano\tesla\per\ampere",
                            0.047, 2.0, 0.094),),
    uncertainty_statement="U = k·u with k = 2 (ν_eff = 60).",
    conditions=(Condition("Ambient field", "48 732 nT"),),
    standards=(Standard("GEM Systems GSM-19 SIM-19001", "overhauser",
                        "PTB 4711 (calibrated 2026-03-01, due 2027-03-01)"),),
    details=(("Repetitions used", "50 of 50"),),
    software_version="0.1.0",
)


def parse(xml: bytes) -> ET.Element:
    return ET.fromstring(xml)


def test_a_certificate_is_schema_valid_and_states_the_pdf_digits():
    xml = render_dcc(DOCUMENT)
    assert dcc_problems(xml) == []
    root = parse(xml)
    assert root.findtext("dcc:administrativeData/dcc:coreData/dcc:uniqueIdentifier",
                         namespaces=NS) == "GL-2026-000042"
    real = root.find(".//dcc:result/dcc:data/dcc:quantity/si:real", NS)
    assert real.findtext("si:value", namespaces=NS) == "46498.065"
    assert real.findtext("si:unit", namespaces=NS) == r"\nano\tesla\per\ampere"
    mu = real.find("si:measurementUncertaintyUnivariate/si:expandedMU", NS)
    assert mu.findtext("si:valueExpandedMU", namespaces=NS) == "0.094"
    assert mu.findtext("si:coverageFactor", namespaces=NS) == "2"
    assert mu.findtext("si:coverageProbability", namespaces=NS) == "0.95"
    # the same digits the PDF prints (certificates/rounding.py)
    assert DOCUMENT.results[0].printed() == ("46498.065 nT/A", "0.094 nT/A")
    statements = [e.text for e in root.iterfind(".//dcc:statement/dcc:declaration/dcc:content",
                                                NS)]
    assert RESULTS_RELATE_ONLY in statements
    assert any("GSM-19 SIM-19001" in s and "PTB 4711" in s for s in statements)
    assert root.find(".//dcc:reportAmendedSubstituted", NS) is None


def test_an_amendment_names_the_certificate_it_replaces():
    xml = render_dcc(replace(DOCUMENT, number="GL-2026-000043", replaces="GL-2026-000042",
                             amendment_reason="customer address corrected"))
    assert dcc_problems(xml) == []
    amended = parse(xml).find(".//dcc:coreData/dcc:reportAmendedSubstituted", NS)
    assert amended.findtext("dcc:typeOfChange", namespaces=NS) == "amended"
    assert amended.findtext("dcc:replacedUniqueIdentifier", namespaces=NS) == "GL-2026-000042"


@pytest.mark.parametrize("breakage", ["missing identifier", "order", "bad date"])
def test_the_validator_finds_what_is_wrong(breakage):
    """The check can fail: a certificate broken in three ways is reported, with the place."""
    root = parse(render_dcc(DOCUMENT))
    core = root.find(".//dcc:coreData", NS)
    if breakage == "missing identifier":
        core.remove(core.find("dcc:uniqueIdentifier", NS))
    elif breakage == "order":  # coreData is a sequence (administrativeData is xs:all)
        issue_date = core.find("dcc:issueDate", NS)
        core.remove(issue_date)
        core.insert(0, issue_date)
    else:
        core.find("dcc:beginPerformanceDate", NS).text = "2026-13-01"
    problems = dcc_problems(ET.tostring(root, encoding="utf-8", xml_declaration=True))
    assert problems, breakage
    assert all("/" in p for p in problems)  # each names where it is
