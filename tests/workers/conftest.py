import pytest


@pytest.fixture(scope="module")
def demo_system(client, auth_headers, demo_data):
    systems = client.get("/api/v1/coil-systems", headers=auth_headers).json()["items"]
    return next(s for s in systems if "virtual lab" in s["name"])
