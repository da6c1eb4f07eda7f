"""Demo data: a user, the PTB-like Braunbek coil system and its instruments."""

from datetime import date, timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session

from gausslab.auth import service as auth_service
from gausslab.auth.models import Role
from gausslab.lab import service as lab_service
from gausslab.lab.models import CoilSystem
from gausslab.lab.schemas import CoilAxisBase, CoilSystemCreate, InstrumentBase, InstrumentKind

DEMO_EMAIL = "demo@gausslab.example"
DEMO_PASSWORD = "gausslab-demo"
DEMO_COIL_SYSTEM = "Braunbek B1 (virtual lab)"


def seed_demo(session: Session) -> None:
    """Idempotent: adds what is missing."""
    if auth_service.get_by_email(session, DEMO_EMAIL) is None:
        auth_service.create_user(
            session, email=DEMO_EMAIL, password=DEMO_PASSWORD, role=Role.technician
        )
    if session.scalar(select(CoilSystem).where(CoilSystem.name == DEMO_COIL_SYSTEM)) is None:
        lab_service.create_coil_system(
            session,
            CoilSystemCreate(
                name=DEMO_COIL_SYSTEM,
                kind="braunbek",
                description="Tri-axial Braunbek system of the virtual lab (constants as PTB's).",
                axes=[
                    CoilAxisBase(name="X", orientation="N-S", approx_constant_nt_per_a=46500,
                                 resistance_ohm=12.0, max_current_a=1.2),
                    CoilAxisBase(name="Y", orientation="E-W", approx_constant_nt_per_a=48140,
                                 resistance_ohm=12.5, max_current_a=1.2),
                    CoilAxisBase(name="Z", orientation="vertical", approx_constant_nt_per_a=49850,
                                 resistance_ohm=13.0, max_current_a=1.2),
                ],
            ),
            actor=None,
        )
        due = date.today() + timedelta(days=365)
        for kind, make, model, serial in [
            (InstrumentKind.overhauser, "GEM Systems", "GSM-19", "SIM-19001"),
            (InstrumentKind.current_source, "ADCMT", "6243", "SIM-6243-X"),
            (InstrumentKind.current_source, "ADCMT", "6243", "SIM-6243-Y"),
            (InstrumentKind.current_source, "ADCMT", "6243", "SIM-6243-Z"),
        ]:
            lab_service.create_instrument(
                session,
                InstrumentBase(kind=kind, make=make, model=model, serial=serial,
                               calibration_interval_days=365, calibration_due=due),
                actor=None,
            )
