"""``POST /maps/{id}/trial``: the site trial through the service (server.routes.simulations)."""

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from tests.server.test_api import ADMIN, OPEN_MAP, PLUS, make_settings


@pytest.fixture
def client(tmp_path):
    # Room for two candidates × 2 runs × 8 agents × 40 steps.
    with TestClient(create_app(make_settings(tmp_path, max_simulation_agent_steps=2 * 2 * 8 * 40))) as c:
        yield c


@pytest.fixture
def plus_id(client):
    return client.post("/maps", json={"map": PLUS}, headers=ADMIN).json()["id"]


def test_the_trial_scores_every_candidate_on_the_same_seeds_and_chooses(client, plus_id):
    r = client.post(f"/maps/{plus_id}/trial", json={"candidates": ["baseline", "tiny"], "runs": 2, "seed": 7})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["seeds"] == [7, 8] and out["steps"] == 40 and out["margin"] == 0.02
    assert [s["policy"] for s in out["scores"]] == ["baseline", "tiny"]
    # The scores are those of a simulation of each candidate with the same seeds and horizon.
    for score in out["scores"]:
        sim = client.post(f"/maps/{plus_id}/simulations", json={"policy": score["policy"], "runs": 2, "seed": 7})
        rinf = [m["Rinf"] for m in sim.json()["metrics"] if m["Rinf"] is not None]
        assert score["scored"] == len(rinf)
        assert score["Rinf"] == (pytest.approx(sum(rinf) / len(rinf)) if rinf else None)
    base, tiny = (s["Rinf"] if s["Rinf"] is not None else -1 for s in out["scores"])
    assert out["chosen"] == ("tiny" if tiny > base + 0.02 else "baseline")
    # A margin no candidate can clear keeps the first.
    r = client.post(f"/maps/{plus_id}/trial", json={"candidates": ["baseline", "tiny"], "runs": 2, "margin": 1})
    assert r.json()["chosen"] == "baseline"


def test_trial_refusals_name_what_is_wrong(client, plus_id):
    def post(body, map_id=plus_id):
        return client.post(f"/maps/{map_id}/trial", json=body)

    r = post({"candidates": ["baseline", "nope"], "runs": 2})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == "candidates" and "nope" in r.text
    r = post({"candidates": ["baseline", "baseline"], "runs": 2})
    assert r.status_code == 422 and "repeated: baseline" in r.text
    r = post({"candidates": ["baseline", "tiny", "expert"], "runs": 2})
    assert r.status_code == 413 and r.json()["detail"][0]["loc"] == "candidates"
    assert post({"candidates": []}).status_code == 422
    assert post({"candidates": ["baseline"], "margin": -0.1}).status_code == 422
    assert post({"candidates": ["baseline"], "runs": 3}).status_code == 413  # past max_simulation_runs
    plain = client.post("/maps", json={"map": OPEN_MAP}, headers=ADMIN).json()["id"]
    r = post({"candidates": ["baseline"], "runs": 2}, plain)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == "map"
    assert post({"candidates": ["baseline"], "runs": 2}, "missing").status_code == 404
