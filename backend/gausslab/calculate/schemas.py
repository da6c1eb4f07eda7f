"""Request and response bodies of the stateless calculators (DESIGN "Contracts").

Units as everywhere at the boundary: nT, A, nT/A, degrees, m.  ``uncertainty``
values are standard uncertainties (k = 1).  NaN and infinity are refused.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Pair = Annotated[list[Finite], Field(min_length=2, max_length=2)]
Triple = Annotated[list[Finite], Field(min_length=3, max_length=3)]


class Body(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


# -- shared pieces -----------------------------------------------------------------------------
class MonteCarloRequest(Body):
    """Monte Carlo (JCGM 101) with a fixed number of trials."""

    trials: Annotated[int, Field(ge=1_000, le=1_000_000)] = 100_000
    seed: Annotated[int, Field(ge=0, lt=2**63)] | None = Field(
        default=None, description="Omit to draw one; the seed used is returned.")


class MonteCarloResponse(BaseModel):
    trials: int
    mean: float
    standard_uncertainty: float
    interval_95: list[float] = Field(description="Probabilistically symmetric 95 % interval.")
    shortest_interval_95: list[float]
    gum_validated: bool = Field(description="JCGM 101 §8 check of y ± U(95 %) against interval_95, "
                                            "tolerance from 1 significant digit of u.")
    seed: int
    failed_trials: int = Field(description="Trials whose model could not be evaluated (e.g. the "
                                           "solve did not converge); excluded from the statistics.")


class BudgetRowResponse(BaseModel):
    quantity: str
    unit: str
    description: str
    estimate: float
    standard_uncertainty: float
    distribution: str
    uncertainty_type: str
    degrees_of_freedom: float | None = Field(description="null for infinite")
    sensitivity: float
    contribution: float
    share: float


class BudgetResponse(BaseModel):
    output: str
    unit: str
    estimate: float
    rows: list[BudgetRowResponse]
    combined_standard_uncertainty: float
    effective_degrees_of_freedom: float | None = Field(description="null for infinite")
    coverage_factor: float = Field(description="k for 95 % from the t-distribution with nu_eff")
    expanded_uncertainty: float


# -- coil constant ----------------------------------------------------------------------------
class CoilReading(Body):
    current_a: Finite
    field_nt: Positive


class CoilConstantUncertainty(Body):
    current_a: NonNegative
    field_nt: NonNegative
    ambient_nt: NonNegative


class CoilConstantRequest(Body):
    """Coil constant from readings at >= 2 distinct non-zero currents (eq. 20, or least
    squares for more levels) and the ambient field of the zero-current step."""

    ambient_nt: Positive
    readings: Annotated[list[CoilReading], Field(min_length=2, max_length=1000)]
    uncertainty: CoilConstantUncertainty | None = None
    monte_carlo: MonteCarloRequest | None = None

    @model_validator(mode="after")
    def _check(self) -> CoilConstantRequest:
        currents = {r.current_a for r in self.readings if r.current_a != 0}
        if len(currents) < 2:
            raise ValueError("readings need at least two different non-zero currents "
                             "(e.g. +I and -I)")
        _needs_uncertainty(self.monte_carlo, self.uncertainty)
        return self


class CoilConstantResponse(BaseModel):
    constant_nt_per_a: float
    standard_uncertainty_nt_per_a: float | None = None
    budget: BudgetResponse | None = None
    monte_carlo: MonteCarloResponse | None = None


# -- orthogonality ----------------------------------------------------------------------------
class OrthogonalityReading(Body):
    currents_a: Pair
    field_nt: Positive


class OrthogonalityUncertainty(Body):
    current_a: NonNegative
    field_nt: NonNegative
    ambient_nt: NonNegative
    constants_nt_per_a: Annotated[list[NonNegative], Field(min_length=2, max_length=2)]


class OrthogonalityRequest(Body):
    """Angle between coil axes A and B from >= 3 readings with both coils excited
    (use all four polarity combinations), with the constants from the coil-constant
    calibration and the ambient field of the zero steps."""

    ambient_nt: Positive
    constants_nt_per_a: Annotated[list[Positive], Field(min_length=2, max_length=2)]
    readings: Annotated[list[OrthogonalityReading], Field(min_length=3, max_length=1000)]
    uncertainty: OrthogonalityUncertainty | None = Field(
        default=None, description="With field_nt > 0, a fit whose residual rms exceeds 5 x field_nt "
                                  "is refused (422).")
    monte_carlo: MonteCarloRequest | None = None

    @model_validator(mode="after")
    def _check(self) -> OrthogonalityRequest:
        excited = sum(1 for r in self.readings if r.currents_a[0] != 0 and r.currents_a[1] != 0)
        if excited < 3:
            raise ValueError(f"need at least 3 readings with both coils excited, got {excited}")
        _needs_uncertainty(self.monte_carlo, self.uncertainty)
        return self


class OrthogonalityResponse(BaseModel):
    angle_deg: float
    ambient_elevation_deg: float = Field(description="|delta|: the sign cannot be determined")
    ambient_azimuth_deg: float
    residual_rms_nt: float
    standard_uncertainty_deg: float | None = None
    monte_carlo: MonteCarloResponse | None = None


# -- magnetometer in a calibrated coil system ----------------------------------------------------
class MagnetometerReading(Body):
    currents_a: Triple = Field(description="Currents in the x, y, z coils.")
    reading_nt: Triple = Field(description="Outputs of sensor axes U, V, W.")
    ambient_nt: Positive = Field(description="Remote scalar magnetometer, simultaneous.")


class MagnetometerRequest(Body):
    """Tri-axial magnetometer in a calibrated coil system, no field nulling (thesis eq. 33).

    Give the offsets from a shield measurement, or the ambient direction in the coil
    frame to fit them.
    """

    coil_constants_nt_per_a: Annotated[list[Positive], Field(min_length=3, max_length=3)]
    coil_angles_deg: Triple = Field(description="alpha_xy, alpha_xz, alpha_yz")
    readings: Annotated[list[MagnetometerReading], Field(min_length=5, max_length=10_000)]
    gradient_nt: Finite = 0.0
    offset_nt: Triple | None = None
    ambient_unit_vector: Triple | None = None

    @model_validator(mode="after")
    def _check(self) -> MagnetometerRequest:
        if (self.offset_nt is None) == (self.ambient_unit_vector is None):
            raise ValueError("give exactly one of offset_nt (shield measurement) or "
                             "ambient_unit_vector (to fit the offsets)")
        return self


class MagnetometerResponse(BaseModel):
    sensitivity: list[float]
    offset_nt: list[float]
    offset_fitted: bool
    axis_angles_deg: list[float] = Field(description="(U,V), (U,W), (V,W)")
    axis_angles_standard_uncertainty_deg: list[float]
    delta_deg: list[float] = Field(description="Olsen non-orthogonality angles")
    delta_standard_uncertainty_deg: list[float]
    residual_rms_nt: list[float]
    degrees_of_freedom: int


# -- homogeneity --------------------------------------------------------------------------------
CoilSystemKind = Literal["helmholtz", "square_helmholtz", "maxwell", "braunbek", "lee_whiting",
                         "merritt_3", "merritt_4", "alldred_scollar", "rubens"]


class HomogeneityRequest(Body):
    """Field homogeneity of a standard coil system (thesis Tables 1-3)."""

    system: CoilSystemKind
    size_m: Positive = Field(description="Radius for circular systems, side for square ones.")
    turns: Positive = 1.0
    tolerance: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)] = 1e-4
    sensor_half_size_m: Annotated[list[NonNegative], Field(min_length=3, max_length=3)] | None = None
    sensor_center_m: Triple = Field(default_factory=lambda: [0.0, 0.0, 0.0])


class HomogeneityResponse(BaseModel):
    center_field_nt_per_a: float
    homogeneous_radius_m: float
    homogeneous_cube_half_side_m: float
    sensor_max_relative_deviation: float | None = None
    sensor_u_relative: float | None = Field(default=None, description="rectangular, a/sqrt(3)")


def _needs_uncertainty(monte_carlo, uncertainty) -> None:
    if monte_carlo is not None and uncertainty is None:
        raise ValueError("monte_carlo needs uncertainty: the input distributions come from it")
