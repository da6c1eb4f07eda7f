"""Every table, imported in one place for Alembic and the app."""

from gausslab.audit.models import AuditEvent
from gausslab.auth.models import User
from gausslab.certificates.models import Certificate
from gausslab.db import Base
from gausslab.lab.models import CoilAxis, CoilSystem, Instrument
from gausslab.runs.models import Result, Run, RunStep, Sample

__all__ = ["AuditEvent", "Base", "Certificate", "CoilAxis", "CoilSystem", "Instrument", "Result", "Run",
           "RunStep", "Sample", "User"]
