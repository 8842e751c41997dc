"""Per-agent status of velocity answers (server.services.agents): REST and WebSocket alike."""

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from tests.server.test_api import ADMIN, PLUS, make_settings

# Two rooms, 3 blocks wide each, with no door between them.
SPLIT = {"version": 1, "name": "split", "width": 8, "height": 4, "obstacles": [[3, 0, 5, 4]]}
GOAL = [3.5, 5.5]
CASES = [  # (agent, status) on PLUS (agent radius 0.3)
    ({"position": [2.5, 0.5], "goal": GOAL}, "ok"),
    ({"position": [3.3, 5.2], "goal": GOAL}, "at_goal"),  # in the goal's block (3, 5), not on the goal
    ({"position": [-1.0, 2.5], "goal": GOAL}, "off_map"),
    ({"position": [2.5, 6.5], "tentative_velocity": [0.2, 0]}, "off_map"),
    ({"position": [1.0, 1.0], "goal": GOAL}, "in_obstacle"),  # inside obstacles[0]
    ({"position": [2.2, 2.1], "goal": GOAL}, "in_obstacle"),  # free block, 0.2 from obstacles[0]: within r
    ({"position": [2.5, 0.1], "tentative_velocity": [0.2, 0]}, "in_obstacle"),  # 0.1 from the wall
    ({"position": [2.5, 0.5], "goal": [1.0, 1.0]}, "unreachable"),  # goal inside an obstacle
    ({"position": [2.5, 0.5], "goal": [9.0, 1.0]}, "unreachable"),  # goal off the map
    ({"position": [2.5, 0.5], "goal": [2.5, 5.9]}, "unreachable"),  # goal closer than r to the wall
    ({"position": [3.5, 5.5], "tentative_velocity": [0.2, 0]}, "ok"),  # no goal: never at_goal
]


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(make_settings(tmp_path))) as c:
        yield c


def _upload(client, spec):
    r = client.post("/maps", json={"map": spec}, headers=ADMIN)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _check(out, want):
    assert out["status"] == want
    v = np.array(out["velocities"])
    moving = np.array([s == "ok" for s in want])
    assert (v[~moving] == 0).all()
    assert (np.linalg.norm(v[moving], axis=1) > 0).all() and (np.linalg.norm(v, axis=1) <= 0.2 + 1e-9).all()


def test_each_status_over_rest_and_websocket(client):
    map_id = _upload(client, PLUS)
    body = {"agents": [a for a, _ in CASES]}
    want = [s for _, s in CASES]
    rest = client.post(f"/maps/{map_id}/velocities", json=body).json()
    _check(rest, want)
    with client.websocket_connect(f"/maps/{map_id}/stream") as ws:
        ws.send_json(body)
        streamed = ws.receive_json()
    _check(streamed, want)
    assert np.allclose(streamed["velocities"], rest["velocities"])
    # Alone, each agent gets the status it got in the batch.
    for agent, status in CASES:
        assert client.post(f"/maps/{map_id}/velocities", json={"agents": [agent]}).json()["status"] == [status]


def test_no_path_to_the_goal_is_unreachable(client):
    map_id = _upload(client, SPLIT)
    agents = [{"position": [1.5, 1.5], "goal": [6.5, 2.5]}, {"position": [1.5, 1.5], "goal": [1.5, 2.5]}]
    _check(client.post(f"/maps/{map_id}/velocities", json={"agents": agents}).json(), ["unreachable", "ok"])


def test_status_is_in_the_schema(client):
    props = client.get("/openapi.json").json()["components"]["schemas"]["VelocitiesOut"]["properties"]
    assert "in_obstacle" in str(props["status"]) and "blocks per step" in props["velocities"]["description"]


# Model and scenario must agree on the agents ----------------------------------------------------

@pytest.mark.parametrize("agent, loc, numbers", [
    ({"radius": 0.4, "v_max": 0.2}, "agent.radius", ("0.4", "0.3")),
    ({"radius": 0.3, "v_max": 0.1}, "agent.v_max", ("0.1", "0.2")),
])
def test_scenario_agent_must_match_the_model(client, agent, loc, numbers):
    r = client.post("/maps", json={"map": {**PLUS, "agent": agent}, "model": "tiny"}, headers=ADMIN)
    assert r.status_code == 422
    (item,) = r.json()["detail"]
    assert item["loc"] == loc and all(n in item["msg"] for n in numbers) and "tiny" in item["msg"], item
    assert client.get("/maps").json() == []
