"""Issuing certificates: numbered, rendered once in three files, hashed, signed, never
changed. An amendment is a new certificate naming the one it replaces; a revocation is a
record of its own. Verification needs no login."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

from sqlalchemy import func, or_, select
from sqlalchemy.orm import Session, selectinload

from gausslab import __version__
from gausslab.audit import service as audit
from gausslab.auth.models import User
from gausslab.certificates import signing
from gausslab.certificates.dcc import dcc_problems, render_dcc
from gausslab.certificates.document import (
    CertificateDocument,
    Condition,
    Party,
    RepetitionFigure,
    ReportedResult,
    Standard,
)
from gausslab.certificates.models import RENDERINGS, Certificate, CertificateRevocation
from gausslab.certificates.pdf import render_pdf
from gausslab.certificates.rounding import reported
from gausslab.certificates.schemas import CertificateRequest
from gausslab.db import utcnow
from gausslab.errors import Conflict, Invalid, NotFound
from gausslab.runs import service as runs_service
from gausslab.runs.models import Procedure, Result, Run, RunState
from gausslab.settings import get_settings

#: a certificate is issued for an approved run only (technician submits, reviewer approves)
ISSUABLE_STATES = {RunState.approved}
SI_UNITS = {"nT/A": r"\nano\tesla\per\ampere", "deg": r"\degree", "nT": r"\nano\tesla",
            "1": r"\one"}
THESIS = "thesis 'Optimization methods in magnetic measurements'"
METHODS = {
    Procedure.coil_constant: (
        ("Scalar calibration of the coil constant with an Overhauser magnetometer: zero, +I, "
        "−I steps repeated, the constant per repetition in closed form"),
        f"{THESIS}, eq. 20; SCIENCE.md §1"),
    Procedure.orthogonality: (
        ("Scalar calibration of the angle between two coil axes: both axes excited in four "
        "polarity combinations, the corrected double-coil model fitted by Levenberg–Marquardt"),
        f"{THESIS}, §3.2 'Double coil'; SCIENCE.md §2"),
    Procedure.magnetometer: (
        ("Calibration of a tri-axial magnetometer in a calibrated coil system without field "
        "nulling: seven ±25 µT field vectors"),
        f"{THESIS}, ch. 4, eq. 33; SCIENCE.md §4"),
}


def certificate_number(certificate_id: int, year: int) -> str:
    return f"GL-{year}-{certificate_id:06d}"


def _uncertainty_statement(result: Result) -> str:
    details = result.details
    coverage = details.get("coverage", f"k = {result.coverage_factor:.2f}")
    if details.get("budget"):
        mc = details.get("monte_carlo") or {}
        validated = ("; a Monte Carlo propagation (JCGM 101, M = "
                     f"{mc.get('trials')}) validates it" if mc.get("gum_validated") else
                     "; a Monte Carlo propagation (JCGM 101) was made and did not validate the "
                     "GUM interval at the stated tolerance" if mc else "")
        budget = details["budget"] if isinstance(details["budget"], dict) else {}
        n_eff = details.get("n_effective")
        type_a = (f", s/√n_eff with n_eff = {n_eff:.1f}" if isinstance(n_eff, int | float)
                  and n_eff > 1 else ", from the fit's residuals" if details.get("n") == 1
                  else "")
        version = f" (version {budget['version']})" if budget.get("version") else ""
        return ("The expanded uncertainty U = k·u combines the repeatability of the "
                f"repetitions (type A{type_a}) with the type B contributions of the run's "
                f"uncertainty budget{version} (GUM, JCGM 100), {coverage}{validated}. It "
                "corresponds to a coverage probability of approximately 95 %.")
    n_eff = details.get("n_effective")
    allowance = (f", with an effective number of repetitions of {n_eff:.1f} allowing for "
                 "their correlation in time" if isinstance(n_eff, int | float) else "")
    return (f"The expanded uncertainty is U = k·u with {coverage}. It contains the type A "
            f"component only (the scatter of the repetitions{allowance}); type B "
            "contributions are not included.")


def build_result_text(result: Result) -> tuple[str, str]:
    """The value and U as the certificate prints them."""
    return reported(result.value, result.expanded_uncertainty, result.unit)


def item_text(run: Run) -> str:
    return _item(run)[0]


def _item(run: Run) -> tuple[str, str]:
    system = run.coil_system
    axes = run.axes
    if run.procedure == Procedure.magnetometer:
        return (f"Tri-axial magnetometer calibrated in coil system '{system.name}'",
                str(run.parameters.get("device_under_test") or f"run {run.id}"))
    axis_text = ", ".join(f"{a.name} ({a.orientation})" for a in system.axes if a.name in axes)
    return ((f"Coil system '{system.name}' ({system.kind.replace('_', ' ')}), "
            f"axis {axis_text}"), f"{system.name} / {'-'.join(axes)}")


def _standards(run: Run) -> tuple[Standard, ...]:
    in_force = {c.instrument_id: c for c in run.certificates_in_force}
    out = []
    for instrument in run.instruments:
        cert = in_force.get(instrument.id)
        out.append(Standard(
            name=instrument.label, kind=instrument.kind.replace("_", " "),
            certificate=(f"{cert.issuer} {cert.certificate_number} (calibrated "
                         f"{cert.calibration_date}, due {cert.due_date})" if cert else None)))
    return tuple(out)


def _conditions(run: Run) -> tuple[Condition, ...]:
    details = run.result.details
    out = []
    ambient = details.get("ambient_nt") or details.get("mean_ambient_nt")
    if isinstance(ambient, list) and ambient:
        values = [a for a in ambient if isinstance(a, int | float)]
        if values:
            out.append(Condition("Ambient field during the sequence",
                                 f"{min(values):.0f} nT to {max(values):.0f} nT (zero steps)"))
    elif isinstance(ambient, int | float):
        out.append(Condition("Ambient field during the sequence", f"{ambient:.0f} nT"))
    site = run.coil_system.site
    if site is not None:
        known = site.ambient or {}
        parts = [f"{known[k]:.6g} {unit}" for k, unit in (
            ("magnitude_nt", "nT"), ("inclination_deg", "° inclination"),
            ("declination_deg", "° declination")) if known.get(k) is not None]
        if known.get("noise_peak_to_peak_nt") is not None:
            parts.append(f"5-minute peak-to-peak noise {known['noise_peak_to_peak_nt']:.3g} nT")
        out.append(Condition(f"Site {site.name}", "; ".join(parts) if parts
                             else "no ambient survey on record"))
    out.append(Condition("Station", run.station))
    return tuple(out)


def _figures(result: Result) -> tuple[RepetitionFigure, ...]:
    details = result.details
    values = details.get("per_repetition_nt_per_a") or details.get("per_repetition_deg")
    times = details.get("repetition_time_s")
    if not (isinstance(values, list) and isinstance(times, list) and len(values) == len(times)):
        return ()
    pairs = [(float(t), float(v)) for t, v in zip(times, values, strict=True)
             if isinstance(v, int | float) and isinstance(t, int | float) and math.isfinite(v)]
    if len(pairs) < 2:
        return ()
    return (RepetitionFigure(
        caption=f"{result.quantity} per repetition, their mean and ±U (k = "
                f"{result.coverage_factor:.2f})",
        y_label=result.unit, time_s=tuple(t for t, _ in pairs),
        values=tuple(v for _, v in pairs), mean=result.value,
        expanded_uncertainty=result.expanded_uncertainty),)


def _details(run: Run) -> tuple[tuple[str, str], ...]:
    details = run.result.details
    rows = []
    if "n" in details:
        planned = run.parameters.get("repetitions")
        rows.append(("Repetitions used", f"{details['n']}" + (f" of {planned}" if planned
                                                             else "")))
    excluded = details.get("excluded") or []
    rows.append(("Excluded repetitions", "; ".join(f"#{r}: {why}" for r, why in excluded)
                 if excluded else "none"))
    if run.parameters.get("current_a") is not None:
        rows.append(("Current", f"±{run.parameters['current_a']} A"))
    rows.append(("Method details", str(details.get("method", "—"))))
    rows.append(("Run", f"{run.id} (operator {run.operator.email})"))
    return tuple(rows)


def build_document(run: Run, *, number: str, issued_by: User, issued_at,
                   request: CertificateRequest, replaces: Certificate | None = None,
                   reason: str | None = None) -> CertificateDocument:
    settings = get_settings()
    result = run.result
    if run.procedure not in METHODS:
        raise Invalid(f"run {run.id} is a {run.procedure.replace('_', ' ')}; it has no "
                      "calibration certificate")
    method, reference = METHODS[run.procedure]
    item, identification = _item(run)
    lab = Party(settings.lab_name, tuple(p.strip() for p in settings.lab_address.split(";")
                                         if p.strip()), settings.lab_country)
    customer = (Party(request.customer.name, tuple(request.customer.address))
                if request.customer else Party(settings.lab_name, lab.address,
                                               settings.lab_country))
    return CertificateDocument(
        number=number, laboratory=lab, customer=customer, item=item,
        item_identification=request.item_identification or identification,
        item_manufacturer=request.item_manufacturer, method=method, method_reference=reference,
        performed_from=run.started_at or run.created_at,
        performed_to=run.finished_at or run.started_at or run.created_at,
        issued_at=issued_at, authorised_by=issued_by.email, authorised_role=issued_by.role,
        results=(ReportedResult(
            name=result.quantity[:1].upper() + result.quantity[1:], value=result.value,
            unit=result.unit, si_unit=SI_UNITS.get(result.unit, result.unit),
            standard_uncertainty=result.standard_uncertainty,
            coverage_factor=result.coverage_factor,
            expanded_uncertainty=result.expanded_uncertainty),),
        uncertainty_statement=_uncertainty_statement(result), conditions=_conditions(run),
        standards=_standards(run), details=_details(run), figures=_figures(result),
        replaces=replaces.number if replaces else None, amendment_reason=reason,
        software_version=__version__)


@dataclass(frozen=True)
class RenderedFiles:
    pdf: bytes
    dcc_xml: bytes
    json_document: bytes


def render_files(document: CertificateDocument) -> RenderedFiles:
    dcc = render_dcc(document)
    if problems := dcc_problems(dcc):  # our own fault, never the user's: refuse to issue it
        raise RuntimeError("the DCC rendering is not schema-valid: " + "; ".join(problems[:5]))
    as_json = json.dumps(document.as_json(), sort_keys=True, ensure_ascii=False, indent=1)
    return RenderedFiles(render_pdf(document), dcc, as_json.encode())


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _issue(session: Session, run: Run, *, issued_by: User, request: CertificateRequest,
           replaces: Certificate | None = None, reason: str | None = None) -> Certificate:
    issued_at = utcnow()
    certificate = Certificate(
        number=f"pending-{run.result.id}-{issued_at.timestamp()}", result=run.result,
        issued_by=issued_by, issued_at=issued_at, sha256="", pdf=b"",
        replaces_id=replaces.id if replaces else None, amendment_reason=reason)
    session.add(certificate)
    session.flush()  # the number comes from the id
    certificate.number = certificate_number(certificate.id, issued_at.year)
    document = build_document(run, number=certificate.number, issued_by=issued_by,
                              issued_at=issued_at, request=request, replaces=replaces,
                              reason=reason)
    files = render_files(document)
    key = signing.signing_key()
    certificate.pdf, certificate.dcc_xml = files.pdf, files.dcc_xml
    certificate.json_document = files.json_document
    certificate.dcc_sha256 = _sha256(files.dcc_xml)
    certificate.json_sha256 = _sha256(files.json_document)
    certificate.pdf_signature = key.sign(files.pdf)
    certificate.dcc_signature = key.sign(files.dcc_xml)
    certificate.json_signature = key.sign(files.json_document)
    certificate.signing_key_id = key.key_id
    certificate.sha256 = _sha256(files.pdf)  # last: from here on the row is immutable
    session.flush()
    audit.record(session, actor=issued_by, action="amend" if replaces else "issue",
                 entity=certificate, changes={
                     "number": certificate.number, "result_id": run.result.id,
                     "sha256": certificate.sha256, "dcc_sha256": certificate.dcc_sha256,
                     "json_sha256": certificate.json_sha256,
                     "signing_key_id": certificate.signing_key_id,
                     "replaces": replaces.number if replaces else None, "reason": reason})
    session.expire(run.result, ["certificates"])
    return certificate


def issue_for_run(session: Session, run_id: int, *, issued_by: User,
                  request: CertificateRequest | None = None) -> Certificate:
    """Issue the certificate of an approved run; asking again returns the one in force."""
    run = runs_service.get_run(session, run_id)
    if run.state not in ISSUABLE_STATES or run.result is None:
        raise Invalid(f"run {run_id} is {run.state}; a certificate is issued for an approved "
                      "run (the technician submits it, a second person approves it)")
    if run.result.certificate is not None:
        return run.result.certificate
    return _issue(session, run, issued_by=issued_by, request=request or CertificateRequest())


def amend(session: Session, certificate_id: int, *, issued_by: User, reason: str,
          request: CertificateRequest) -> Certificate:
    """A new certificate for the same result that replaces ``certificate_id``, which is then
    "amended"; the old one and its files stay as they were."""
    old = get_certificate(session, certificate_id)
    if old.status != "valid":
        raise Conflict(f"certificate {old.number} is {old.status}; only a valid certificate "
                       "can be amended")
    run = runs_service.get_run(session, old.result.run_id)
    return _issue(session, run, issued_by=issued_by, request=_carried_over(old, request),
                  replaces=old, reason=reason)


def _carried_over(old: Certificate, request: CertificateRequest) -> CertificateRequest:
    """What the amendment does not restate is as the replaced certificate said it."""
    if old.json_document is None:
        return request
    said = json.loads(old.json_document)
    customer = said.get("customer") or {}
    given = request.model_dump(exclude_unset=True, exclude_none=True)
    return CertificateRequest.model_validate({
        "customer": {"name": customer.get("name"), "address": customer.get("address") or []}
        if customer.get("name") else None,
        "item_identification": said.get("item_identification"),
        "item_manufacturer": said.get("item_manufacturer"),
    } | {k: v for k, v in given.items() if k in CertificateRequest.model_fields})


def revoke(session: Session, certificate_id: int, *, revoked_by: User, reason: str
           ) -> Certificate:
    certificate = get_certificate(session, certificate_id)
    if certificate.status == "revoked":
        raise Conflict(f"certificate {certificate.number} is already revoked")
    revocation = CertificateRevocation(certificate_id=certificate.id, reason=reason,
                                       revoked_by=revoked_by)
    session.add(revocation)
    session.flush()
    audit.record(session, actor=revoked_by, action="revoke", entity=certificate,
                 changes={"number": certificate.number, "reason": reason})
    session.expire(certificate, ["revocation"])
    return certificate


def get_certificate(session: Session, certificate_id: int) -> Certificate:
    certificate = session.get(Certificate, certificate_id)
    if certificate is None:
        raise NotFound(f"certificate {certificate_id} does not exist")
    return certificate


def certificates_query(*, q: str | None = None, status: str | None = None,
                       procedure: str | None = None, coil_system_id: int | None = None,
                       issued_from=None, issued_to=None):
    """Certificates newest first, for the auditors' portal; ``status`` is valid, amended or
    revoked."""
    query = (select(Certificate).join(Certificate.result).join(Result.run)
             .options(selectinload(Certificate.result).selectinload(Result.run),
                      selectinload(Certificate.revocation), selectinload(Certificate.replaced_by),
                      selectinload(Certificate.replaces), selectinload(Certificate.issued_by))
             .order_by(Certificate.issued_at.desc(), Certificate.id.desc()))
    if q:
        query = query.where(func.lower(Certificate.number).like(f"%{q.lower()}%"))
    if procedure:
        query = query.where(Run.procedure == procedure)
    if coil_system_id is not None:
        query = query.where(Run.coil_system_id == coil_system_id)
    if issued_from is not None:
        query = query.where(Certificate.issued_at >= issued_from)
    if issued_to is not None:
        query = query.where(Certificate.issued_at < issued_to)
    revoked = select(CertificateRevocation.id).where(
        CertificateRevocation.certificate_id == Certificate.id).exists()
    amended_ids = select(Certificate.replaces_id).where(Certificate.replaces_id.isnot(None))
    if status == "revoked":
        query = query.where(revoked)
    elif status == "amended":
        query = query.where(~revoked, Certificate.id.in_(amended_ids.scalar_subquery()))
    elif status == "valid":
        query = query.where(~revoked, Certificate.id.notin_(amended_ids.scalar_subquery()))
    return query


# -- public verification ------------------------------------------------------------------

def find_by_number(session: Session, number: str) -> Certificate | None:
    """By number, whatever its case and surrounding blanks (numbers are GL-YYYY-NNNNNN)."""
    return session.scalar(select(Certificate).where(
        func.upper(Certificate.number) == number.strip().upper()))


def find_by_file(session: Session, content: bytes) -> tuple[Certificate | None, str, str]:
    """(certificate, which file, sha256) of an uploaded file; the certificate is None when
    no issued file has that hash."""
    digest = _sha256(content)
    certificate = session.scalar(select(Certificate).where(or_(
        Certificate.sha256 == digest, Certificate.dcc_sha256 == digest,
        Certificate.json_sha256 == digest)))
    if certificate is None:
        return None, "", digest
    which = next(name for name in RENDERINGS if certificate.issued_file(name)[1] == digest)
    return certificate, which, digest


def file_facts(certificate: Certificate) -> list[dict[str, Any]]:
    """Each file's hash and signature, the signature checked against the stored bytes."""
    key = signing.signing_key()
    out = []
    for name in RENDERINGS:
        content, digest, signature = certificate.issued_file(name)
        if digest is None:
            continue
        out.append({"file": name, "sha256": digest, "signature": signature,
                    "signature_valid": bool(signature) and certificate.signing_key_id
                    == key.key_id and signing.verify(content, signature, key.public)})
    return out
