"""Every table, imported in one place for Alembic and the app."""

from gausslab.audit.models import AuditEvent
from gausslab.auth.models import User
from gausslab.budgets.models import BudgetTemplate, RunBudget
from gausslab.certificates.models import Certificate, CertificateRevocation
from gausslab.comparisons.models import Comparison, ComparisonEntry
from gausslab.db import Base
from gausslab.lab.models import (
    CoilAxis,
    CoilParameterSet,
    CoilSystem,
    Instrument,
    InstrumentCertificate,
    Site,
    SiteSurvey,
)
from gausslab.reviews.models import RunReview
from gausslab.runs.models import Result, Run, RunStep, Sample

__all__ = ["AuditEvent", "Base", "BudgetTemplate", "Certificate", "CertificateRevocation", "CoilAxis", "CoilParameterSet",
           "CoilSystem", "Comparison", "ComparisonEntry", "Instrument", "InstrumentCertificate",
           "Result", "Run", "RunBudget", "RunReview", "RunStep", "Sample", "Site", "SiteSurvey", "User"]
