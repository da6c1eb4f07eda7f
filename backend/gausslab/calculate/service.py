"""Calculators: request bodies -> science library -> response bodies.

Every function raises ``ValueError`` with a message for the user when the input
cannot be evaluated; the router turns it into a 422.
"""

from __future__ import annotations

import math

import numpy as np

from gausslab.calculate import schemas
from gausslab.science import homogeneity, magnetometer, montecarlo
from gausslab.science.coil_constant import coil_constant_readings_model, constant_least_squares
from gausslab.science.gum import Budget, evaluate_budget
from gausslab.science.measurement import MeasurementModel
from gausslab.science.orthogonality import (
    REJECTION_FACTOR,
    orthogonality_budget,
    orthogonality_model,
    solve_orthogonality,
)

#: n_dig for the GUM validation of a fixed-M run: 1 digit keeps the tolerance above the
#: Monte Carlo noise of >= 10^3 trials (2 digits need the adaptive procedure).
VALIDATION_DIGITS = 1


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _budget(budget: Budget) -> schemas.BudgetResponse:
    return schemas.BudgetResponse(
        output=budget.output, unit=budget.output_unit, estimate=budget.estimate,
        rows=[schemas.BudgetRowResponse(
            quantity=r.quantity, unit=r.unit, description=r.description, estimate=r.estimate,
            standard_uncertainty=r.standard_uncertainty, distribution=r.distribution,
            uncertainty_type=r.uncertainty_type, degrees_of_freedom=_finite_or_none(r.degrees_of_freedom),
            sensitivity=r.sensitivity, contribution=r.contribution, share=r.share)
            for r in budget.rows],
        combined_standard_uncertainty=budget.combined_standard_uncertainty,
        effective_degrees_of_freedom=_finite_or_none(budget.effective_degrees_of_freedom),
        coverage_factor=budget.coverage_factor(p=0.95),
        expanded_uncertainty=budget.expanded_uncertainty(p=0.95))


def _monte_carlo(model: MeasurementModel, budget: Budget,
                 request: schemas.MonteCarloRequest) -> schemas.MonteCarloResponse:
    if budget.combined_standard_uncertainty == 0:
        raise ValueError("all uncertainties are zero: nothing to propagate by Monte Carlo")
    res = montecarlo.run(model=model, trials=request.trials, seed=request.seed)
    check = montecarlo.validate_gum(
        estimate=budget.estimate, standard_uncertainty=budget.combined_standard_uncertainty,
        expanded_uncertainty=budget.expanded_uncertainty(p=0.95), mc=res, n_dig=VALIDATION_DIGITS)
    return schemas.MonteCarloResponse(
        trials=res.trials, mean=res.mean, standard_uncertainty=res.standard_uncertainty,
        interval_95=list(res.interval), shortest_interval_95=list(res.shortest_interval),
        gum_validated=check.validated, seed=res.seed, failed_trials=res.failed)


def coil_constant(request: schemas.CoilConstantRequest) -> schemas.CoilConstantResponse:
    current = np.array([r.current_a for r in request.readings])
    field = np.array([r.field_nt for r in request.readings])
    fit = constant_least_squares(current_a=current, field_nt=field, ambient_nt=request.ambient_nt)
    response = schemas.CoilConstantResponse(constant_nt_per_a=fit.constant_nt_per_a)
    u = request.uncertainty
    if u is None:
        return response
    if current.size > 2 and u.field_nt > 0 and fit.residual_rms_nt > REJECTION_FACTOR * u.field_nt:
        raise ValueError(
            f"residual rms {fit.residual_rms_nt:.3g} nT is more than {REJECTION_FACTOR:g} x the field "
            f"uncertainty {u.field_nt:.3g} nT: the readings do not fit one coil constant "
            "(check the ambient field and the current signs)")
    model = coil_constant_readings_model(current_a=current, field_nt=field, ambient_nt=request.ambient_nt,
                                         current_u_a=u.current_a, field_u_nt=u.field_nt,
                                         ambient_u_nt=u.ambient_nt)
    budget = evaluate_budget(model=model)
    response.standard_uncertainty_nt_per_a = budget.combined_standard_uncertainty
    response.budget = _budget(budget)
    if request.monte_carlo is not None:
        response.monte_carlo = _monte_carlo(model, budget, request.monte_carlo)
    return response


def orthogonality(request: schemas.OrthogonalityRequest) -> schemas.OrthogonalityResponse:
    currents = np.array([r.currents_a for r in request.readings])
    field = np.array([r.field_nt for r in request.readings])
    u = request.uncertainty
    noise = u.field_nt if u is not None and u.field_nt > 0 else None
    fit = solve_orthogonality(currents_a=currents, field_nt=field, ambient_nt=request.ambient_nt,
                              constants_nt_per_a=request.constants_nt_per_a, noise_nt=noise)
    if not fit.accepted:
        raise ValueError(fit.rejection_reason)
    response = schemas.OrthogonalityResponse(
        angle_deg=fit.angle_deg, ambient_elevation_deg=fit.ambient_elevation_deg,
        ambient_azimuth_deg=fit.ambient_azimuth_deg, residual_rms_nt=fit.residual_rms_nt)
    if u is None:
        return response
    model = orthogonality_model(currents_a=currents, field_nt=field, ambient_nt=request.ambient_nt,
                                constants_nt_per_a=request.constants_nt_per_a, current_u_a=u.current_a,
                                field_u_nt=u.field_nt, ambient_u_nt=u.ambient_nt,
                                constants_u_nt_per_a=u.constants_nt_per_a)
    budget = orthogonality_budget(model=model)
    response.standard_uncertainty_deg = budget.combined_standard_uncertainty
    if request.monte_carlo is not None:
        response.monte_carlo = _monte_carlo(model, budget, request.monte_carlo)
    return response


def magnetometer_calibration(request: schemas.MagnetometerRequest) -> schemas.MagnetometerResponse:
    res = magnetometer.calibrate_in_coil_system(
        reading_nt=[r.reading_nt for r in request.readings],
        current_a=[r.currents_a for r in request.readings],
        coil_constants_nt_per_a=request.coil_constants_nt_per_a,
        coil_angles_deg=request.coil_angles_deg,
        ambient_nt=[r.ambient_nt for r in request.readings], gradient_nt=request.gradient_nt,
        offset_nt=request.offset_nt, ambient_unit_vector=request.ambient_unit_vector)
    return schemas.MagnetometerResponse(
        sensitivity=res.sensitivity.tolist(), offset_nt=res.offset_nt.tolist(),
        offset_fitted=res.offset_fitted, axis_angles_deg=res.axis_angles_deg.tolist(),
        axis_angles_standard_uncertainty_deg=np.sqrt(np.diag(res.axis_angles_covariance)).tolist(),
        delta_deg=res.delta_deg.tolist(),
        delta_standard_uncertainty_deg=np.sqrt(np.diag(res.delta_covariance)).tolist(),
        residual_rms_nt=res.residual_rms_nt.tolist(), degrees_of_freedom=res.dof)


_SYSTEMS = {
    "helmholtz": (homogeneity.helmholtz, "radius_m"),
    "square_helmholtz": (homogeneity.square_helmholtz, "side_m"),
    "maxwell": (homogeneity.maxwell, "radius_m"),
    "braunbek": (homogeneity.braunbek, "radius_m"),
    "lee_whiting": (homogeneity.lee_whiting, "radius_m"),
    "merritt_3": (homogeneity.merritt_3, "side_m"),
    "merritt_4": (homogeneity.merritt_4, "side_m"),
    "alldred_scollar": (homogeneity.alldred_scollar, "side_m"),
    "rubens": (homogeneity.rubens, "side_m"),
}


def coil_homogeneity(request: schemas.HomogeneityRequest) -> schemas.HomogeneityResponse:
    factory, size_name = _SYSTEMS[request.system]
    system = factory(**{size_name: request.size_m}, turns=request.turns)
    response = schemas.HomogeneityResponse(
        center_field_nt_per_a=homogeneity.center_field_nt_per_a(system=system),
        homogeneous_radius_m=homogeneity.homogeneous_radius_m(system=system, tolerance=request.tolerance),
        homogeneous_cube_half_side_m=homogeneity.homogeneous_cube_half_side_m(
            system=system, tolerance=request.tolerance))
    if request.sensor_half_size_m is not None:
        sensor = homogeneity.sensor_volume_variation(
            system=system, half_size_m=request.sensor_half_size_m, center_m=request.sensor_center_m)
        response.sensor_max_relative_deviation = sensor.max_relative_deviation
        response.sensor_u_relative = sensor.u_relative
    return response
