"""Stateless calculators for any authenticated user (DESIGN "Contracts")."""

from collections.abc import Callable
from typing import TypeVar

from fastapi import APIRouter, HTTPException, status

from gausslab.calculate import schemas, service
from gausslab.deps import CurrentUser

router = APIRouter(prefix="/calculate", tags=["calculate"])

T = TypeVar("T")


def _evaluate(calculation: Callable[[], T]) -> T:
    """Run a calculation; input the science cannot evaluate is the client's error (422)."""
    try:
        return calculation()
    except ValueError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, detail=str(exc)) from exc


@router.post("/coil-constant", response_model=schemas.CoilConstantResponse,
             response_model_exclude_unset=True)
def coil_constant(body: schemas.CoilConstantRequest, user: CurrentUser) -> schemas.CoilConstantResponse:
    """Coil constant from readings at two or more currents, with GUM budget and Monte Carlo."""
    return _evaluate(lambda: service.coil_constant(body))


@router.post("/orthogonality", response_model=schemas.OrthogonalityResponse,
             response_model_exclude_unset=True)
def orthogonality(body: schemas.OrthogonalityRequest, user: CurrentUser) -> schemas.OrthogonalityResponse:
    """Angle between two coil axes (corrected eq. 21), with GUM and Monte Carlo uncertainty."""
    return _evaluate(lambda: service.orthogonality(body))


@router.post("/magnetometer", response_model=schemas.MagnetometerResponse)
def magnetometer(body: schemas.MagnetometerRequest, user: CurrentUser) -> schemas.MagnetometerResponse:
    """Tri-axial magnetometer calibrated in a calibrated coil system (thesis eq. 33)."""
    return _evaluate(lambda: service.magnetometer_calibration(body))


@router.post("/homogeneity", response_model=schemas.HomogeneityResponse,
             response_model_exclude_unset=True)
def homogeneity(body: schemas.HomogeneityRequest, user: CurrentUser) -> schemas.HomogeneityResponse:
    """Homogeneous region of a standard coil system and the field variation over a sensor."""
    return _evaluate(lambda: service.coil_homogeneity(body))
