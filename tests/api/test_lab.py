import secrets


def coil_system_body(**changes):
    body = {
        "name": f"Helmholtz {secrets.token_hex(3)}",
        "kind": "helmholtz",
        "axes": [
            {"name": "X", "orientation": "N-S", "approx_constant_nt_per_a": 46500,
             "resistance_ohm": 12, "max_current_a": 1.0},
            {"name": "Y", "orientation": "E-W", "approx_constant_nt_per_a": 48100,
             "resistance_ohm": 12, "max_current_a": 1.0},
        ],
    }
    return body | changes


def test_create_list_get_coil_system(client, auth_headers):
    body = coil_system_body()
    created = client.post("/api/v1/coil-systems", json=body, headers=auth_headers)
    assert created.status_code == 201, created.text
    system = created.json()
    assert [a["name"] for a in system["axes"]] == ["X", "Y"]
    assert system["axes"][1]["approx_constant_nt_per_a"] == 48100

    fetched = client.get(f"/api/v1/coil-systems/{system['id']}", headers=auth_headers).json()
    assert fetched == system
    page = client.get("/api/v1/coil-systems", params={"limit": 500}, headers=auth_headers).json()
    assert system["id"] in [s["id"] for s in page["items"]]
    assert page["total"] >= 1 and page["limit"] == 500


def test_duplicate_name_is_409(client, auth_headers):
    body = coil_system_body()
    assert client.post("/api/v1/coil-systems", json=body, headers=auth_headers).status_code == 201
    again = client.post("/api/v1/coil-systems", json=body, headers=auth_headers)
    assert again.status_code == 409
    assert body["name"] in again.json()["detail"]


def test_bad_coil_system_is_422_naming_the_field(client, auth_headers):
    body = coil_system_body()
    body["axes"][0]["max_current_a"] = -1
    response = client.post("/api/v1/coil-systems", json=body, headers=auth_headers)
    assert response.status_code == 422
    assert "axes.0.max_current_a" in response.json()["detail"]

    body = coil_system_body()
    body["axes"][1]["name"] = "X"
    response = client.post("/api/v1/coil-systems", json=body, headers=auth_headers)
    assert response.status_code == 422 and "unique" in response.json()["detail"]


def test_unknown_coil_system_is_404(client, auth_headers):
    response = client.get("/api/v1/coil-systems/999999", headers=auth_headers)
    assert response.status_code == 404
    assert response.json() == {"detail": "coil system 999999 does not exist"}


def test_instruments(client, auth_headers):
    body = {"kind": "overhauser", "make": "GEM Systems", "model": "GSM-19",
            "serial": secrets.token_hex(4), "calibration_due": "2027-06-30"}
    created = client.post("/api/v1/instruments", json=body, headers=auth_headers)
    assert created.status_code == 201
    assert created.json()["calibration_due"] == "2027-06-30"
    bad = client.post("/api/v1/instruments", json=body | {"kind": "teapot"}, headers=auth_headers)
    assert bad.status_code == 422 and "kind" in bad.json()["detail"]


def test_health_and_docs(client):
    assert client.get("/api/v1/health").json()["database"] == "ok"
    assert client.get("/docs").status_code == 200
    assert client.get("/api/v1/nothing-here").status_code == 404
