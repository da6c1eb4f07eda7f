"""Issuing certificates: numbered, rendered once, hashed, never changed."""

import hashlib

from sqlalchemy import select
from sqlalchemy.orm import Session

from gausslab import __version__
from gausslab.audit import service as audit
from gausslab.auth.models import User
from gausslab.certificates.models import Certificate
from gausslab.certificates.pdf import CertificateContent, render_certificate
from gausslab.db import utcnow
from gausslab.errors import Invalid, NotFound
from gausslab.runs import service as runs_service
from gausslab.runs.models import Run, RunState
from gausslab.settings import get_settings

ISSUABLE_STATES = {RunState.solved, RunState.reviewed, RunState.approved}


def certificate_number(certificate_id: int, year: int) -> str:
    return f"GL-{year}-{certificate_id:06d}"


def _content(run: Run, number: str, issued_by: User, issued_at) -> CertificateContent:
    result = run.result
    details = result.details
    axis = run.axis
    excluded = details.get("excluded", [])
    return CertificateContent(
        number=number,
        lab_name=get_settings().lab_name,
        issued_at=issued_at,
        issued_by=issued_by.email,
        item=f"Coil system '{run.coil_system.name}' ({run.coil_system.kind}), "
        f"axis {axis.name} ({axis.orientation})",
        procedure="Scalar calibration of the coil constant with an Overhauser magnetometer: "
        "zero, +I, -I steps repeated (closed form, thesis eq. 20)",
        measured_from=run.started_at,
        measured_to=run.finished_at or run.started_at,
        quantity="Coil constant",
        value=result.value,
        unit=result.unit,
        standard_uncertainty=result.standard_uncertainty,
        coverage_factor=result.coverage_factor,
        expanded_uncertainty=result.expanded_uncertainty,
        uncertainty_statement=(
            f"The expanded uncertainty is U = k·u with {details['coverage']}. It contains "
            "the type A component only (the standard deviation of the mean of the "
            f"repetitions, with an effective number of repetitions of {details['n_effective']:.1f} "
            "allowing for their correlation in time); type B contributions are not included."
        ),
        rows=[
            ["Current", f"±{run.parameters['current_a']} A"],
            ["Repetitions used", f"{details['n']} of {run.parameters['repetitions']}"],
            ["Standard deviation s", f"{details['std_dev_nt_per_a']:.3f} nT/A"],
            ["Excluded repetitions",
             "; ".join(f"#{r}: {why}" for r, why in excluded) if excluded else "none"],
        ],
        software_version=__version__,
    )


def issue_for_run(session: Session, run_id: int, *, issued_by: User) -> Certificate:
    """Issue the certificate of a solved run; asking again returns the one issued."""
    run = runs_service.get_run(session, run_id)
    if run.state not in ISSUABLE_STATES or run.result is None:
        raise Invalid(f"run {run_id} is {run.state}; a certificate needs a solved run")
    existing = session.scalar(select(Certificate).where(Certificate.result_id == run.result.id))
    if existing is not None:
        return existing
    issued_at = utcnow()
    certificate = Certificate(
        number=f"pending-{run.result.id}", result=run.result, issued_by=issued_by,
        issued_at=issued_at, sha256="", pdf=b"",
    )
    session.add(certificate)
    session.flush()  # the number comes from the id
    certificate.number = certificate_number(certificate.id, issued_at.year)
    certificate.pdf = render_certificate(_content(run, certificate.number, issued_by, issued_at))
    certificate.sha256 = hashlib.sha256(certificate.pdf).hexdigest()
    session.flush()
    audit.record(session, actor=issued_by, action="issue", entity=certificate,
                 changes={"number": certificate.number, "result_id": run.result.id,
                          "sha256": certificate.sha256})
    return certificate


def get_certificate(session: Session, certificate_id: int) -> Certificate:
    certificate = session.get(Certificate, certificate_id)
    if certificate is None:
        raise NotFound(f"certificate {certificate_id} does not exist")
    return certificate
