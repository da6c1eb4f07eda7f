"""Starting and watching runs through the API, for the worker tests."""

from tests.helpers import wait_for

FINISHED = {"solved", "failed", "aborted"}


def start_run(client, headers, system, **changes):
    body = {"coil_system_id": system["id"], "axis": "X", "current_a": 0.95,
            "repetitions": 6, "dwell_s": 12, "dead_band_s": 3} | changes
    response = client.post("/api/v1/runs", json=body, headers=headers)
    assert response.status_code == 201, response.text
    assert response.json()["state"] == "queued"
    return response.json()


def wait_finished(client, headers, run_id, timeout=60.0):
    def finished():
        run = client.get(f"/api/v1/runs/{run_id}", headers=headers).json()
        return run if run["state"] in FINISHED else None

    return wait_for(finished, timeout=timeout, what=f"run {run_id} to finish")


def all_samples(client, headers, run_id):
    samples, after = [], 0
    while page := client.get(f"/api/v1/runs/{run_id}/samples", params={"after_id": after},
                             headers=headers).json()["items"]:
        samples += page
        after = page[-1]["id"]
    return samples
