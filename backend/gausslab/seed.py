"""Demo data: a user, the virtual lab's site, the PTB-like Braunbek coil system at it and
its instruments."""

from datetime import timedelta
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from gausslab.auth import service as auth_service
from gausslab.auth.models import Role
from gausslab.comparisons.demo import seed_thesis_comparisons
from gausslab.db import utcnow
from gausslab.lab import service as lab_service
from gausslab.lab.models import CoilSystem, Instrument, Site
from gausslab.lab.schemas import (
    CoilAxisBase,
    CoilGeometry,
    CoilSystemCreate,
    CoilSystemUpdate,
    InstrumentBase,
    InstrumentCertificateCreate,
    InstrumentKind,
    InstrumentUpdate,
    SiteCreate,
    SiteSurveyCreate,
    utc_today,
)
from gausslab.sim.lab import SHUNT_OHM, U_SHUNT_OHM
from gausslab.sim.presets import get_preset

DEMO_EMAIL = "demo@gausslab.example"
DEMO_PASSWORD = "gausslab-demo"
#: The demo's second persons (four eyes: nobody approves their own run), same password
DEMO_COLLEAGUES = {Role.reviewer: "reviewer@gausslab.example",
                   Role.signer: "signer@gausslab.example",
                   Role.auditor: "auditor@gausslab.example",
                   Role.admin: "admin@gausslab.example"}
DEMO_COIL_SYSTEM = "Braunbek B1 (virtual lab)"
DEMO_SITE = "Virtual lab (PTB preset)"
#: the Braunbek winding the homogeneity map is drawn for (radius of the inner pair)
DEMO_GEOMETRY = CoilGeometry(radius_m=0.5)


def seed_demo(session: Session) -> None:
    """Idempotent: adds what is missing."""
    seed_thesis_comparisons(session)
    for role, email in {Role.technician: DEMO_EMAIL, **DEMO_COLLEAGUES}.items():
        if auth_service.get_by_email(session, email) is None:
            auth_service.create_user(session, email=email, password=DEMO_PASSWORD, role=role)
    site = _demo_site(session)
    system = session.scalar(select(CoilSystem).where(CoilSystem.name == DEMO_COIL_SYSTEM))
    if system is not None and (system.site_id is None or system.geometry is None):
        lab_service.update_coil_system(session, system.id, CoilSystemUpdate(
            version=system.version, site_id=system.site_id or site.id,
            geometry=system.geometry or DEMO_GEOMETRY), actor=None)
    if system is None:
        lab_service.create_coil_system(
            session,
            CoilSystemCreate(
                name=DEMO_COIL_SYSTEM,
                kind="braunbek",
                description="Tri-axial Braunbek system of the virtual lab (constants as PTB's).",
                geometry=DEMO_GEOMETRY,
                site_id=site.id,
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
    _seed_instruments(session)


def _demo_site(session: Session) -> Site:
    """The virtual lab's site, its ambient field surveyed as the PTB preset has it."""
    site = session.scalar(select(Site).where(Site.name == DEMO_SITE))
    if site is not None:
        return site
    site = lab_service.create_site(session, SiteCreate(
        name=DEMO_SITE, location="virtual lab (gausslab sim --preset ptb)",
        description="The emulated lab: ambient field and noise of PTB Braunschweig's Braunbek "
                    "hall (thesis 3.5)."), actor=None)
    ptb = get_preset("ptb")
    lab_service.add_survey(session, site.id, SiteSurveyCreate(
        measured_at=utcnow(), magnitude_nt=ptb.ambient_magnitude_nt,
        inclination_deg=ptb.ambient_inclination_deg,
        declination_deg=ptb.ambient_declination_deg,
        noise_peak_to_peak_nt=ptb.ambient_peak_to_peak_nt,
        note="the virtual lab's PTB preset: |B_E|, inclination and declination of thesis 3.5 "
             "and its median 5-minute peak-to-peak"), actor=None)
    return site


def _serial(port: str, **settings: Any) -> dict[str, Any]:
    return {"port": port, "baudrate": 9600, **settings}


_GSM19_ACCURACY = [{"kind": "absolute", "value": 0.1, "unit": "nT",
                    "note": "absolute accuracy (GEM Systems GSM-19 data sheet)"}]
_ADCMT_6243_ACCURACY = [  # typical of the 6243's 2 A range: not checked against its data sheet
    {"kind": "ppm_of_reading", "ppm": 200, "note": "typical (0.02 % of setting), 1 year"},
    {"kind": "absolute", "value": 5e-6, "unit": "A", "note": "typical (5 µA), 1 year"},
]
_34401A_ACCURACY = [  # Agilent 34401A user's guide: DC voltage, 10 V range, 1 year, 23 ± 5 °C
    {"kind": "ppm_of_reading", "ppm": 35, "note": "10 V range, 1 year, 23 °C ± 5 °C"},
    {"kind": "ppm_of_range", "ppm": 5, "range": 10, "unit": "V",
     "note": "10 V range, 1 year, 23 °C ± 5 °C"},
]
#: (kind, make, model, serial, connection, accuracy) of the demo instruments
DEMO_INSTRUMENTS = [
    (InstrumentKind.overhauser, "GEM Systems", "GSM-19", "SIM-19001",
     _serial("/dev/ttyUSB0", timeout_s=3.0), _GSM19_ACCURACY),
    *((InstrumentKind.current_source, "ADCMT", "6243", f"SIM-6243-{axis}",
       _serial(f"/dev/ttyUSB{n}"), _ADCMT_6243_ACCURACY)
      for n, axis in enumerate("XYZ", start=1)),
    (InstrumentKind.voltmeter, "Agilent", "34401A", "SIM-34401-1",
     _serial("/dev/ttyUSB4", stopbits=2), _34401A_ACCURACY),  # RS-232: 8N2, fixed 2 stop bits
    (InstrumentKind.shunt, "Fluke", "742A-1", "SIM-742A-1", None, None),
]
#: The shunt's calibration certificate received (its value defines the current): the
#: virtual lab's shunt as certified, sim.lab.SHUNT_OHM with U = 2·U_SHUNT_OHM (k = 2).
DEMO_SHUNT_CERTIFICATE = {
    "issuer": "Gausslab demo calibration service", "certificate_number": "DEMO-742A-1-001",
    "values": [{"quantity": "resistance", "value": SHUNT_OHM, "unit": "Ω",
                "expanded_uncertainty": 2 * U_SHUNT_OHM, "coverage_factor": 2.0}],
}


def _seed_instruments(session: Session) -> None:
    """The virtual lab's instruments with their connections and accuracy specifications,
    and the shunt's certificate: what is missing is added, an instrument seeded without a
    specification gets one (audited)."""
    today = utc_today()
    for kind, make, model, serial, connection, accuracy in DEMO_INSTRUMENTS:
        instrument = session.scalar(select(Instrument).where(
            Instrument.make == make, Instrument.model == model, Instrument.serial == serial))
        if instrument is None:
            instrument = lab_service.create_instrument(session, InstrumentBase(
                kind=kind, make=make, model=model, serial=serial, calibration_interval_days=365,
                calibration_due=today + timedelta(days=365), connection=connection,
                accuracy=accuracy), actor=None)
        elif instrument.connection is None and instrument.accuracy is None and (
                connection or accuracy):
            lab_service.update_instrument(session, instrument.id, InstrumentUpdate(
                version=instrument.version, connection=connection, accuracy=accuracy),
                actor=None)
        if not instrument.certificates:  # each standard traceable through a certificate
            received = (DEMO_SHUNT_CERTIFICATE if kind == InstrumentKind.shunt else {
                "issuer": "Gausslab demo calibration service",
                "certificate_number": f"DEMO-{serial}-001", "values": []})
            lab_service.add_certificate(session, instrument.id, InstrumentCertificateCreate(
                **received, calibration_date=today - timedelta(days=30)), actor=None)
