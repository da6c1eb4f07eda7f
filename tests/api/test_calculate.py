"""Stateless calculators: POST /api/v1/calculate/* (DESIGN "Contracts")."""

import math

import pytest

URL = "/api/v1/calculate"

# PTB Braunbek X axis (thesis Table 13) and X-Y sequence (Table 15), Table 14 constants
PTB_X = {"ambient_nt": 49_160.0,
         "readings": [{"current_a": 0.95, "field_nt": 77_650.0}, {"current_a": -0.95, "field_nt": 52_020.0}]}
PTB_XY = {
    "ambient_nt": 49_160.0,
    "constants_nt_per_a": [46_498.16, 48_143.03],
    "readings": [{"currents_a": [ia, ib], "field_nt": 1000 * f} for ia, ib, f in
                 [(-0.96, 1.2, 77.80), (-0.95, 1.3, 81.27), (0.8, 1.3, 95.41), (0.9, -1.5, 104.58)]],
}


def post(client, path, body, headers):
    return client.post(f"{URL}/{path}", json=body, headers=headers)


def test_calculators_need_an_authenticated_user(client):
    assert client.post(f"{URL}/coil-constant", json=PTB_X).status_code == 401
    assert client.post(f"{URL}/orthogonality", json=PTB_XY).status_code == 401


def test_coil_constant_ptb_table13_gives_table14(client, auth_headers):
    response = post(client, "coil-constant", PTB_X, auth_headers)
    assert response.status_code == 200, response.text
    body = response.json()
    assert set(body) == {"constant_nt_per_a"}
    assert body["constant_nt_per_a"] == pytest.approx(46_498.16, rel=5e-3)


def test_coil_constant_with_uncertainty_budget_and_monte_carlo(client, auth_headers):
    body = {**PTB_X, "uncertainty": {"current_a": 5e-6, "field_nt": 1.2, "ambient_nt": 1.2},
            "monte_carlo": {"trials": 20_000, "seed": 42}}
    response = post(client, "coil-constant", body, auth_headers)
    assert response.status_code == 200, response.text
    out = response.json()
    assert set(out) == {"constant_nt_per_a", "standard_uncertainty_nt_per_a", "budget", "monte_carlo"}
    u = out["standard_uncertainty_nt_per_a"]
    assert 1.0 < u < 3.0
    rows = {row["quantity"]: row for row in out["budget"]["rows"]}
    assert set(rows) == {"I0", "I1", "B0", "B1", "B_E"}
    assert rows["B_E"]["degrees_of_freedom"] is None  # infinite
    assert sum(row["share"] for row in rows.values()) == pytest.approx(1.0)
    assert math.sqrt(sum(row["contribution"] ** 2 for row in rows.values())) == pytest.approx(u)
    mc = out["monte_carlo"]
    assert set(mc) == {"trials", "mean", "standard_uncertainty", "interval_95", "shortest_interval_95",
                       "gum_validated", "seed", "failed_trials"}
    assert mc["trials"] == 20_000 and mc["seed"] == 42 and mc["failed_trials"] == 0
    assert mc["standard_uncertainty"] == pytest.approx(u, rel=0.03)
    low, high = mc["interval_95"]
    assert low < out["constant_nt_per_a"] < high
    assert mc["gum_validated"] is True
    again = post(client, "coil-constant", body, auth_headers).json()["monte_carlo"]
    assert again == mc  # the seed reproduces the run


def test_orthogonality_ptb_table15_gives_table18(client, auth_headers):
    response = post(client, "orthogonality", PTB_XY, auth_headers)
    assert response.status_code == 200, response.text
    out = response.json()
    assert set(out) == {"angle_deg", "ambient_elevation_deg", "ambient_azimuth_deg", "residual_rms_nt"}
    assert abs(out["angle_deg"] - 90.0067) < 0.25
    assert abs(out["ambient_elevation_deg"] - 67.5) < 0.5
    assert out["residual_rms_nt"] < 3.0


def test_orthogonality_with_uncertainty_and_monte_carlo(client, auth_headers):
    body = {**PTB_XY, "uncertainty": {"current_a": 5e-6, "field_nt": 1.2, "ambient_nt": 1.2,
                                      "constants_nt_per_a": [1.07, 1.15]},
            "monte_carlo": {"trials": 50_000}}
    response = post(client, "orthogonality", body, auth_headers)
    assert response.status_code == 200, response.text
    out = response.json()
    u = out["standard_uncertainty_deg"]
    assert 0.001 < u < 0.01
    mc = out["monte_carlo"]
    assert isinstance(mc["seed"], int) and mc["failed_trials"] == 0
    assert mc["standard_uncertainty"] == pytest.approx(u, rel=0.05)
    assert mc["gum_validated"] is True


@pytest.mark.parametrize(
    ("path", "body", "message"),
    [
        ("coil-constant", {**PTB_X, "ambient_nt": 0.0}, "ambient_nt"),
        ("coil-constant", {**PTB_X, "readings": PTB_X["readings"][:1]}, "readings"),
        ("coil-constant", {**PTB_X, "readings": [{"current_a": 0.95, "field_nt": 77_650.0}] * 2},
         "two different non-zero currents"),
        # both fields below the ambient: S^2 < 0
        ("coil-constant", {**PTB_X, "readings": [{"current_a": 0.95, "field_nt": 40_000.0},
                                                 {"current_a": -0.95, "field_nt": 45_000.0}]}, "S^2"),
        ("coil-constant", {**PTB_X, "readings": [{"current_a": 0.95, "field_nt": -1.0},
                                                 {"current_a": -0.95, "field_nt": 52_020.0}]}, "field_nt"),
        ("coil-constant", {**PTB_X, "monte_carlo": {"trials": 10_000}}, "monte_carlo needs uncertainty"),
        ("coil-constant", {**PTB_X, "uncertainty": {"current_a": 1e-6, "field_nt": 1.0, "ambient_nt": 1.0},
                           "monte_carlo": {"trials": 10}}, "trials"),
        ("orthogonality", {**PTB_XY, "readings": PTB_XY["readings"][:2]}, "readings"),
        ("orthogonality", {**PTB_XY, "constants_nt_per_a": [46_498.16]}, "constants_nt_per_a"),
        ("orthogonality", {**PTB_XY, "readings": [{"currents_a": [1.0, 0.0], "field_nt": 9e4}] * 4},
         "both coils excited"),
        ("orthogonality", {**PTB_XY, "readings": [{"currents_a": [s * 1.0, s * 1.0], "field_nt": 9e4}
                                                  for s in (1, 2, -1, -2)]}, "degenerate"),
        # the printed X-Y readings with Y's constant 5 % off do not fit: refused at 2 nT noise
        ("orthogonality", {**PTB_XY, "constants_nt_per_a": [46_498.16, 50_550.0],
                           "uncertainty": {"current_a": 5e-6, "field_nt": 2.0, "ambient_nt": 2.0,
                                           "constants_nt_per_a": [1.0, 1.0]}}, "residual rms"),
    ],
)
def test_bad_input_is_a_422_that_says_what_is_wrong(client, auth_headers, path, body, message):
    response = post(client, path, body, auth_headers)
    assert response.status_code == 422, response.text
    assert message in response.json()["detail"]


def test_nan_in_json_is_refused(client, auth_headers):
    raw = ('{"ambient_nt": NaN, "readings": [{"current_a": 0.95, "field_nt": 77650}, '
           '{"current_a": -0.95, "field_nt": 52020}]}')
    response = client.post(f"{URL}/coil-constant", content=raw,
                           headers={**auth_headers, "Content-Type": "application/json"})
    assert response.status_code == 422
    assert "ambient_nt" in response.json()["detail"]


def test_homogeneity_of_a_helmholtz_pair(client, auth_headers):
    response = post(client, "homogeneity", {"system": "helmholtz", "size_m": 1.0, "turns": 10,
                                            "sensor_half_size_m": [0.02, 0.02, 0.02]}, auth_headers)
    assert response.status_code == 200, response.text
    out = response.json()
    # B = (4/5)^(3/2) * mu0 * N / R per ampere = 0.7155 * 4*pi*100 * 10 nT
    assert out["center_field_nt_per_a"] == pytest.approx(0.8**1.5 * 4 * math.pi * 100 * 10, rel=1e-6)
    assert 0.05 < out["homogeneous_radius_m"] < 0.5
    assert 0 < out["sensor_max_relative_deviation"] < 1e-4
    assert post(client, "homogeneity", {"system": "helmholtz", "size_m": -1.0}, auth_headers).status_code == 422


def test_magnetometer_calibration_recovers_a_simulated_sensor(client, auth_headers):
    import numpy as np

    rng = np.random.default_rng(0)
    axes = np.array([[1.0, 0.001, -0.002], [0.0015, 1.0, 0.0], [0.0, 0.0005, 1.0]])
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    sensitivity, offset = np.array([1.001, 0.999, 1.0005]), np.array([12.0, -5.0, 3.0])
    constants = np.array([8_506.3, 8_132.2, 5_499.1])
    ambient_vec = np.array([18_900.0, 0.0, 45_300.0])
    currents = np.vstack([np.zeros(3), 2.5 * np.eye(3), -2.5 * np.eye(3), [[2, 2, 2], [-2, 2, -2]]])
    readings = []
    for current in currents:
        b = ambient_vec + constants * current  # orthogonal coil axes for simplicity
        reading = offset + sensitivity * (axes @ b) + rng.normal(0, 0.05, 3)
        readings.append({"currents_a": current.tolist(), "reading_nt": reading.tolist(),
                         "ambient_nt": float(np.linalg.norm(ambient_vec))})
    body = {"coil_constants_nt_per_a": constants.tolist(), "coil_angles_deg": [90.0, 90.0, 90.0],
            "readings": readings, "offset_nt": offset.tolist()}
    response = post(client, "magnetometer", body, auth_headers)
    assert response.status_code == 200, response.text
    out = response.json()
    assert np.allclose(out["sensitivity"], sensitivity, rtol=1e-4)
    expected = np.degrees(np.arccos([axes[0] @ axes[1], axes[0] @ axes[2], axes[1] @ axes[2]]))
    assert np.allclose(out["axis_angles_deg"], expected, atol=0.01)
    neither = {**body, "offset_nt": None}
    assert post(client, "magnetometer", neither, auth_headers).status_code == 422
