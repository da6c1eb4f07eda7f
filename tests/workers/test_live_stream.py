"""The run's live stream (Server-Sent Events): everything recorded arrives once, in order,
with the state as it changes, and a reconnect continues where the stream broke off."""

import json

from tests.workers.runs import all_samples, start_run


def read_stream(client, headers, run_id, *, after=None, limit=None):
    """(event, data, id) messages of the stream, until it ends or ``limit`` are read."""
    messages, fields = [], {}
    params = {"after": after} if after else {}
    with client.stream("GET", f"/api/v1/runs/{run_id}/live", params=params,
                       headers=headers) as response:
        assert response.status_code == 200
        assert response.headers["content-type"].startswith("text/event-stream")
        for line in response.iter_lines():
            if line == "":
                if "event" in fields:
                    messages.append((fields["event"], json.loads(fields["data"]), fields["id"]))
                    if limit and len(messages) >= limit:
                        break
                fields = {}
            elif not line.startswith(":"):
                key, _, value = line.partition(": ")
                fields[key] = value
    return messages


def test_stream_carries_the_whole_record_once_and_ends_when_solved(
    client, auth_headers, demo_system, celery_worker
):
    run = start_run(client, auth_headers, demo_system)
    first = read_stream(client, auth_headers, run["id"], limit=3)
    cursor = first[-1][2]
    rest = read_stream(client, auth_headers, run["id"], after=cursor)  # a reconnect
    messages = first + rest

    streamed = [s["id"] for kind, page, _ in messages if kind == "samples" for s in page["items"]]
    assert streamed == [s["id"] for s in all_samples(client, auth_headers, run["id"])]
    states = [data for kind, data, _ in messages if kind == "run"]
    progress = [s["progress"] for s in states]
    assert progress == sorted(progress) and progress[-1] == 1.0
    assert states[-1]["state"] == "solved"
    assert any(s["step"] and s["state"] == "running" for s in states)
    assert states[-1]["checkpoint"] == states[-1]["repetitions"] == 6

    # After the end nothing new: only the run's state.
    again = read_stream(client, auth_headers, run["id"], after=messages[-1][2])
    assert [kind for kind, _, _ in again] == ["run"]


def test_stream_refuses_a_bad_cursor_and_an_unknown_run(client, auth_headers):
    bad = client.get("/api/v1/runs/1/live", params={"after": "x"}, headers=auth_headers)
    assert bad.status_code == 422 and "is not '<sample id>:<event id>'" in bad.json()["detail"]
    unknown = client.get("/api/v1/runs/999999/live", headers=auth_headers)
    assert unknown.status_code == 404 and "run 999999 does not exist" in unknown.json()["detail"]
    assert client.get("/api/v1/runs/999999/live").status_code == 401
