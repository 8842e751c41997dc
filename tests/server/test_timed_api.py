"""Timed rules served (issue #17, DESIGN §12): velocities (REST and stream) and /rules at a time,
the service clock when the time is left out, bad times refused by name, periods in /models and /maps."""

import json

import numpy as np
import pytest
import torch
from fastapi.testclient import TestClient

from model.grnn import GRNN, GRNNConfig, PHASE, with_period
from model.weights import ModelMeta, save
from server.app import create_app
from tests.server.test_api import ADMIN, PLUS, make_settings, tiny_model

PERIOD = 40
# Tentative-velocity agents (the rule alone) in the plus's free cross.
AGENTS = [{"position": p, "tentative_velocity": v} for p, v in
          [([2.5, 2.5], [0.2, 0.0]), ([3.5, 1.5], [0.0, 0.2]), ([0.5, 2.5], [0.2, 0.0]), ([2.5, 4.5], [0.0, -0.2])]]


def timed_model(directory, seed=1, period=PERIOD):
    """A K=2 timed GRNN whose answers change with phase: large random weights on φ's inputs."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        net = with_period(GRNN(GRNNConfig(k=2)), period)
        w = net.rfu.layers[0].weight
        with torch.no_grad():
            w[:, -PHASE:] = torch.randn(w.shape[0], PHASE, dtype=w.dtype) * 5.0
    return save(directory, net, ModelMeta(radius=0.3, v_max=0.2, method="test", git_hash="test"))


def timed_settings(tmp_path, **overrides):
    """Service settings with two shipped models: ``tiny`` (static, the default) and ``timed``."""
    shipped = tmp_path / "shipped"
    tiny_model(shipped / "tiny")
    timed_model(shipped / "timed")
    return make_settings(tmp_path, **overrides)


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(timed_settings(tmp_path))) as c:
        yield c


def upload(client, model):
    r = client.post("/maps", json={"map": PLUS, "model": model}, headers=ADMIN)
    assert r.status_code == 201, r.text
    return r.json()


def ask(client, map_id, **extra):
    r = client.post(f"/maps/{map_id}/velocities", json={"agents": AGENTS, **extra})
    assert r.status_code == 200, r.text
    return r.json()


def rules(client, map_id, **params):
    r = client.get(f"/maps/{map_id}/rules", params=params)
    assert r.status_code == 200, r.text
    return r.json()


def arrows(answer):
    return np.array([b["velocities"] for b in answer["blocks"]])


# Velocities, REST and stream -------------------------------------------------------------------

def test_a_timed_rule_answers_differently_at_two_phases_and_alike_a_cycle_apart(client):
    m = upload(client, "timed")
    a, b, again = (ask(client, m["id"], time=t) for t in (0, PERIOD // 2, 3 * PERIOD))
    assert np.abs(np.subtract(a["velocities"], b["velocities"])).max() > 1e-2
    assert np.allclose(a["velocities"], again["velocities"], atol=1e-6)
    assert (a["time"], b["time"], a["period"], a["rule"]) == (0, PERIOD // 2, PERIOD, "learned")
    assert all(s == "ok" for s in a["status"])


def test_a_static_rule_answers_identically_at_every_time(client):
    m = upload(client, "tiny")
    plain = ask(client, m["id"])
    assert (plain["time"], plain["period"]) == (None, None)
    for t in (0, 7.5, PERIOD // 2, 1e12):
        timed = ask(client, m["id"], time=t)
        assert timed["velocities"] == plain["velocities"] and timed["status"] == plain["status"]
        assert timed["time"] == t and timed["period"] is None


def test_the_stream_answers_each_message_at_its_own_time(client):
    timed, static = upload(client, "timed"), upload(client, "tiny")
    with client.websocket_connect(f"/maps/{timed['id']}/stream") as ws:
        replies = []
        for t in (0, PERIOD // 2, PERIOD):
            ws.send_json({"agents": AGENTS, "time": t})
            replies.append(ws.receive_json())
    assert [r["time"] for r in replies] == [0, PERIOD // 2, PERIOD] and replies[0]["period"] == PERIOD
    assert np.abs(np.subtract(replies[0]["velocities"], replies[1]["velocities"])).max() > 1e-2
    assert np.allclose(replies[0]["velocities"], replies[2]["velocities"], atol=1e-6)
    # The stream and REST agree at one time.
    assert np.allclose(replies[1]["velocities"], ask(client, timed["id"], time=PERIOD // 2)["velocities"], atol=1e-9)
    with client.websocket_connect(f"/maps/{static['id']}/stream") as ws:
        answers = []
        for t in (None, 0, PERIOD // 2):
            ws.send_json({"agents": AGENTS} if t is None else {"agents": AGENTS, "time": t})
            answers.append(ws.receive_json())
    assert answers[0]["velocities"] == answers[1]["velocities"] == answers[2]["velocities"]
    assert [a["period"] for a in answers] == [None] * 3


# Rules -----------------------------------------------------------------------------------------

def test_rules_of_a_timed_rule_differ_at_two_times_and_static_ones_do_not(client):
    timed, static = upload(client, "timed"), upload(client, "tiny")
    a, b = rules(client, timed["id"], time=0), rules(client, timed["id"], time=PERIOD // 2)
    assert np.abs(arrows(a) - arrows(b)).max() > 1e-2
    assert (a["time"], b["time"], a["period"]) == (0, PERIOD // 2, PERIOD)
    assert np.allclose(arrows(a), arrows(rules(client, timed["id"], time=PERIOD)), atol=1e-6)
    # Another model's field on this map: the static one is the same at every time.
    s0, s1 = rules(client, timed["id"], policy="tiny", time=0), rules(client, timed["id"], policy="tiny", time=13)
    assert s0["blocks"] == s1["blocks"] and s0["period"] is None
    plain = rules(client, static["id"])
    assert (plain["time"], plain["period"]) == (None, None)
    assert rules(client, static["id"], time=PERIOD // 2)["blocks"] == plain["blocks"]
    # A timed model asked on a static map's page (the editor's policy menu) is timed there too.
    assert rules(client, static["id"], policy="timed", time=3)["period"] == PERIOD
    assert rules(client, static["id"], policy="baseline", time=3)["period"] is None
    # The baseline on a timed map reads no clock: no time.
    assert (rules(client, timed["id"], policy="baseline")["time"], rules(client, timed["id"])["period"]) == (None, PERIOD)


# The service clock -----------------------------------------------------------------------------

def test_time_left_out_is_the_clock_since_the_upload_at_the_configured_rate(tmp_path, monkeypatch):
    import server.services.maps as maps

    with TestClient(create_app(timed_settings(tmp_path, steps_per_second=10.0))) as client:
        epoch = 1.8e9  # Unix seconds; epoch + 2.5 is exact in float64
        monkeypatch.setattr(maps, "now", lambda: epoch)
        m = upload(client, "timed")
        assert m["created"] == epoch
        monkeypatch.setattr(maps, "now", lambda: epoch + 2.5)  # 2.5 s after the upload at 10 steps/s: step 25
        clocked = ask(client, m["id"])
        assert (clocked["time"], clocked["period"]) == (25.0, PERIOD)
        assert clocked["velocities"] == ask(client, m["id"], time=25)["velocities"]
        assert not np.allclose(clocked["velocities"], ask(client, m["id"], time=5)["velocities"], atol=1e-3)
        drawn = rules(client, m["id"])
        assert drawn["time"] == 25.0 and drawn["blocks"] == rules(client, m["id"], time=25)["blocks"]
        with client.websocket_connect(f"/maps/{m['id']}/stream") as ws:
            ws.send_json({"agents": AGENTS})
            assert ws.receive_json()["time"] == 25.0
        # A clock a little behind the epoch (another node's) is step 0, never a negative time.
        monkeypatch.setattr(maps, "now", lambda: m["created"] - 1.0)
        assert ask(client, m["id"])["time"] == 0.0
        # Static rules read no clock (the hot path is as before): no time, and the same answer.
        static = upload(client, "tiny")

        def no_clock():
            raise AssertionError("a static rule read the clock")

        monkeypatch.setattr(maps, "now", no_clock)
        assert ask(client, static["id"])["time"] is None and rules(client, static["id"])["time"] is None


# Bad times -------------------------------------------------------------------------------------

BAD_TIMES = [-1, "12", "soon", 1e13, True, [3]]


@pytest.mark.parametrize("bad", BAD_TIMES)
def test_a_bad_time_in_a_request_is_a_422_naming_time(client, bad):
    m = upload(client, "timed")
    r = client.post(f"/maps/{m['id']}/velocities", json={"agents": AGENTS, "time": bad})
    assert r.status_code == 422, r.text
    assert any(d["loc"].startswith("time") for d in r.json()["detail"]), r.json()


@pytest.mark.parametrize("text", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_non_finite_times_are_422s_in_requests_and_streams(client, text):
    m = upload(client, "timed")
    body = '{"agents": %s, "time": %s}' % (json.dumps(AGENTS), text)
    r = client.post(f"/maps/{m['id']}/velocities", content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    assert any(d["loc"].startswith("time") for d in r.json()["detail"]), r.json()
    with client.websocket_connect(f"/maps/{m['id']}/stream") as ws:
        ws.send_text(body)
        reply = ws.receive_json()
        assert reply["error"] == 422 and any(d["loc"].startswith("time") for d in reply["detail"]), reply
        for bad in BAD_TIMES:
            ws.send_json({"agents": AGENTS, "time": bad})
            reply = ws.receive_json()
            assert reply["error"] == 422 and any(d["loc"].startswith("time") for d in reply["detail"]), reply
        ws.send_json({"agents": AGENTS, "time": 5})  # the stream goes on after bad frames
        assert ws.receive_json()["time"] == 5


@pytest.mark.parametrize("bad", ["-1", "soon", "1e13", "nan", "inf", "-inf"])
def test_a_bad_time_of_the_rules_is_a_422_naming_time(client, bad):
    m = upload(client, "timed")
    r = client.get(f"/maps/{m['id']}/rules", params={"time": bad})
    assert r.status_code == 422, r.text
    assert any("time" in d["loc"] for d in r.json()["detail"]), r.json()


# Models ----------------------------------------------------------------------------------------

def test_models_show_their_period(client):
    by_id = {m["id"]: m for m in client.get("/models").json()}
    assert by_id["timed"]["period"] == PERIOD and by_id["tiny"]["period"] is None
    assert client.get("/models/timed").json()["period"] == PERIOD
    assert client.get("/maps/" + upload(client, "timed")["id"]).json()["model"] == "timed"


def test_a_map_shows_its_rules_period_so_a_robot_knows_to_send_its_time(client):
    timed, static = upload(client, "timed"), upload(client, "tiny")
    assert (timed["period"], static["period"]) == (PERIOD, None)
    assert client.get(f"/maps/{timed['id']}").json()["period"] == PERIOD
    assert {m["id"]: m["period"] for m in client.get("/maps").json()} == {timed["id"]: PERIOD, static["id"]: None}


@pytest.mark.parametrize("period", [0, 1, 10**6, 1e300, float("nan")])
def test_a_sidecar_period_out_of_bounds_is_refused_by_name(client, tmp_path, period):
    directory = timed_model(tmp_path / "upload")
    side = json.loads((directory / "model.json").read_text())
    side["architecture"]["period"] = period
    files = {"weights": ("w", (directory / "model.safetensors").read_bytes()), "sidecar": ("s", json.dumps(side))}
    r = client.post("/models", files=files, headers=ADMIN)
    assert r.status_code == 422, r.text
    assert "architecture.period" in r.json()["detail"][0]["msg"]


# The typed client ------------------------------------------------------------------------------

def test_the_client_sends_the_time_on_velocities_rules_and_the_stream(tmp_path):
    from server.client import Client, Retry
    from tests.server.test_api import TOKEN
    from tests.support import service_in_thread

    positions = [a["position"] for a in AGENTS]
    tentative = [a["tentative_velocity"] for a in AGENTS]
    with service_in_thread(timed_settings(tmp_path)) as url:
        service = Client(url, token=TOKEN, retry=Retry(attempts=1))
        m = service.upload_map(PLUS, model="timed")
        a = service.velocities(m.id, positions, tentative=tentative, time=0)
        b = service.velocities(m.id, positions, tentative=tentative, time=PERIOD // 2)
        assert (a.time, a.period, b.time) == (0, PERIOD, PERIOD // 2)
        assert np.abs(a.velocities - b.velocities).max() > 1e-2
        with service.stream(m.id) as stream:
            again = stream.query(positions, tentative=tentative, time=PERIOD // 2)
        assert again.time == PERIOD // 2 and np.allclose(again.velocities, b.velocities, atol=1e-9)
        r0, r1 = service.rules(m.id, time=0), service.rules(m.id, time=PERIOD // 2)
        assert (r0.time, r0.period) == (0, PERIOD) and r0.blocks != r1.blocks
        assert service.rules(m.id, time=5, policy="tiny").period is None
        static = service.upload_map(PLUS, model="tiny")
        plain = service.velocities(static.id, positions, tentative=tentative)
        assert (plain.time, plain.period) == (None, None)
        assert {x.id: x.period for x in service.models()} == {"tiny": None, "timed": PERIOD}
