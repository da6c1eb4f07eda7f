"""The certificate as a PTB Digital Calibration Certificate (DCC 3.3.0, D-SI 2.2.0).

:func:`render_dcc` writes the XML of a :class:`~gausslab.certificates.document.
CertificateDocument`; :func:`dcc_problems` validates XML against PTB's schemas, vendored in
``schemas/dcc`` so that validation works offline. Element order follows the
schema's sequences, which it enforces.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

from gausslab.certificates.document import CertificateDocument, Party, ReportedResult

DCC = "https://ptb.de/dcc"
SI = "https://ptb.de/si"
SCHEMA_VERSION = "3.3.0"
LANG = "en"
ET.register_namespace("dcc", DCC)
ET.register_namespace("si", SI)


#: PTB's schema set, vendored unchanged from shared/reference/dcc (see its README.md)
SCHEMA = Path(__file__).with_name("schemas") / "dcc" / "dcc.xsd"


def _el(parent: ET.Element, tag: str, text: str | None = None, ns: str = DCC,
        **attrs: str) -> ET.Element:
    element = ET.SubElement(parent, f"{{{ns}}}{tag}", attrs)
    if text is not None:
        element.text = text
    return element


def _text(parent: ET.Element, tag: str, text: str) -> ET.Element:
    """A dcc:textType / richContentType element: one content in the certificate's language."""
    element = _el(parent, tag)
    _el(element, "content", text, lang=LANG)
    return element


def _contact(parent: ET.Element, tag: str, party: Party) -> None:
    contact = _el(parent, tag)
    _text(contact, "name", party.name)
    if party.email:
        _el(contact, "eMail", party.email)
    location = _el(contact, "location")
    for line in party.address or ("(no address recorded)",):
        _text(location, "further", line)
    if party.country_code:
        _el(location, "countryCode", party.country_code)


def _quantity(parent: ET.Element, result: ReportedResult) -> None:
    quantity = _el(parent, "quantity", refType="basic_measuredValue")
    _text(quantity, "name", result.name)
    real = _el(quantity, "real", ns=SI)
    value, expanded = result.digits()
    _el(real, "value", value, ns=SI)
    _el(real, "unit", result.si_unit, ns=SI)
    uncertainty = _el(real, "measurementUncertaintyUnivariate", ns=SI)
    mu = _el(uncertainty, "expandedMU", ns=SI)
    _el(mu, "valueExpandedMU", expanded, ns=SI)
    _el(mu, "coverageFactor", f"{result.coverage_factor:.3g}", ns=SI)
    _el(mu, "coverageProbability", f"{result.coverage_probability:g}", ns=SI)
    _el(mu, "distribution", "normal", ns=SI)


def _statement(parent: ET.Element, text: str, *, traceable: bool | None = None,
               ref_type: str | None = None) -> None:
    attrs = {"refType": ref_type} if ref_type else {}
    statement = _el(parent, "statement", **attrs)
    if traceable is not None:
        _el(statement, "traceable", "true" if traceable else "false")
    _text(statement, "declaration", text)


def render_dcc(doc: CertificateDocument) -> bytes:
    """The DCC XML (UTF-8) of ``doc``."""
    root = ET.Element(f"{{{DCC}}}digitalCalibrationCertificate", schemaVersion=SCHEMA_VERSION)
    admin = _el(root, "administrativeData")

    software = _el(_el(admin, "dccSoftware"), "software")
    _text(software, "name", "Gausslab")
    _el(software, "release", doc.software_version or "unknown")
    _el(software, "type", "application")

    core = _el(admin, "coreData")
    _el(core, "countryCodeISO3166_1", doc.laboratory.country_code or "ZZ")
    _el(core, "usedLangCodeISO639_1", LANG)
    _el(core, "mandatoryLangCodeISO639_1", LANG)
    _el(core, "uniqueIdentifier", doc.number)
    _el(core, "beginPerformanceDate", doc.performed_from.date().isoformat())
    _el(core, "endPerformanceDate", doc.performed_to.date().isoformat())
    _el(core, "performanceLocation", "laboratory")
    _el(core, "issueDate", doc.issued_at.date().isoformat())
    if doc.replaces:
        amended = _el(core, "reportAmendedSubstituted")
        _el(amended, "typeOfChange", "amended")
        _el(amended, "replacedUniqueIdentifier", doc.replaces)

    item = _el(_el(admin, "items"), "item")
    _text(item, "name", doc.item)
    if doc.item_manufacturer:
        manufacturer = _el(item, "manufacturer")
        _text(manufacturer, "name", doc.item_manufacturer)
    identification = _el(_el(item, "identifications"), "identification")
    _el(identification, "issuer", "owner")
    _el(identification, "value", doc.item_identification)

    laboratory = _el(admin, "calibrationLaboratory")
    _contact(laboratory, "contact", doc.laboratory)
    _el(laboratory, "cryptElectronicSignature", "true")

    person = _el(_el(admin, "respPersons"), "respPerson")
    person_contact = _el(person, "person")
    _text(person_contact, "name", doc.authorised_by)
    _el(person, "role", doc.authorised_role)
    _el(person, "mainSigner", "true")

    _contact(admin, "customer", doc.customer)

    statements = _el(admin, "statements")
    _statement(statements, doc.traceability_statement, traceable=bool(doc.standards),
               ref_type="basic_traceability")
    _statement(statements, doc.uncertainty_statement, ref_type="basic_uncertainty")
    for text in doc.statements:
        _statement(statements, text)
    if doc.amendment_reason:
        _statement(statements, f"Amendment: {doc.amendment_reason}")

    results = _el(root, "measurementResults")
    measurement = _el(results, "measurementResult")
    _text(measurement, "name", doc.method)
    method = _el(_el(measurement, "usedMethods"), "usedMethod")
    _text(method, "name", doc.method)
    _el(method, "reference", doc.method_reference)
    if doc.standards:
        equipments = _el(measurement, "measuringEquipments")
        for standard in doc.standards:
            equipment = _el(equipments, "measuringEquipment")
            _text(equipment, "name", standard.name)
            if standard.certificate:
                _text(equipment, "description", f"{standard.kind}; certificate "
                      f"{standard.certificate}")
    if doc.conditions:
        conditions = _el(measurement, "influenceConditions")
        for condition in doc.conditions:
            element = _el(conditions, "influenceCondition")
            _text(element, "name", condition.name)
            data = _el(element, "data")
            _text(data, "text", condition.text)
    result_list = _el(measurement, "results")
    for result in doc.results:
        element = _el(result_list, "result")
        _text(element, "name", result.name)
        _quantity(_el(element, "data"), result)
    if doc.details:
        meta = _el(measurement, "measurementMetaData")
        for label, text in doc.details:
            data = _el(meta, "metaData")
            _text(data, "name", label)
            _text(data, "declaration", text)

    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


@lru_cache(maxsize=1)
def _schema():
    import xmlschema  # imported when needed: loading the schema set takes a second

    return xmlschema.XMLSchema(str(SCHEMA))


def dcc_problems(xml: bytes) -> list[str]:
    """Why ``xml`` is not a valid DCC (empty when it is)."""
    return [f"{error.path}: {error.reason}" for error in _schema().iter_errors(xml.decode())]
