"""The viewer with a timed rule (issue #17): the arrows follow the phase of the episode's step, one
computation per phase; the panel shows the phase; static rules as before. A service's map is
asked at the episode's step."""

import numpy as np
import pytest
import torch

viser = pytest.importorskip("viser")

import server.scene as scene  # noqa: E402
from model import LearnedPolicy, load  # noqa: E402
from server.client import Velocities  # noqa: E402
from server.scene import policy_period, rule_arrows  # noqa: E402
from server.viewer import Viewer  # noqa: E402
from server.viewing import ServicePolicy  # noqa: E402
from sim.maps import parse_scenario  # noqa: E402
from sim.rules import BaselinePolicy  # noqa: E402
from sim.world import World  # noqa: E402
from tests.server.test_api import PLUS  # noqa: E402
from tests.server.test_timed_api import PERIOD, timed_model  # noqa: E402
from tests.support import free_port  # noqa: E402


@pytest.fixture
def viewer(tmp_path):
    net, _ = load(timed_model(tmp_path / "timed"))
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    policies = {"timed": lambda world: LearnedPolicy(world, net), "baseline": BaselinePolicy}
    v = Viewer(server, {"plus": parse_scenario(PLUS)}, policies, scenario="plus", policy="timed",
               overrides={"horizon": 400})
    yield v
    v.stop()
    server.stop()


def shown(v):
    return np.asarray(v._nodes["arrows"].points)


def steps(v, n):
    for _ in range(n):
        v.gui_episode.value = "Step"  # the GUI's Step button, through its callback


def test_arrows_follow_the_phase_and_the_panel_shows_it(viewer, monkeypatch):
    policy, goal = viewer.episode.policy, int(viewer.episode.goal_ids[0])
    assert policy_period(policy) == PERIOD
    at_0 = shown(viewer)
    np.testing.assert_allclose(at_0, rule_arrows(policy, viewer.world, goal, step=0), atol=1e-6)
    assert "| phase | 0 / 40 |" in viewer.readout()
    steps(viewer, PERIOD // 2)
    at_half = shown(viewer)
    np.testing.assert_allclose(at_half, rule_arrows(policy, viewer.world, goal, step=PERIOD // 2), atol=1e-6)
    assert at_half.shape != at_0.shape or np.abs(at_half - at_0).max() > 1e-2
    assert "| phase | 20 / 40 |" in viewer.gui_readout.content
    # Each phase is computed once: step 40 is phase 0 again, and the next cycle is all cached.
    calls = []
    real = scene.rule_arrows
    monkeypatch.setattr(scene, "rule_arrows", lambda *a, **k: calls.append(k["step"]) or real(*a, **k))
    steps(viewer, PERIOD // 2)
    assert calls == list(range(PERIOD // 2 + 1, PERIOD))
    np.testing.assert_allclose(shown(viewer), at_0, atol=0)
    steps(viewer, PERIOD)
    assert len(calls) == PERIOD // 2 - 1 and viewer.episode.t == 2 * PERIOD
    # Another group's goal is another field.
    viewer.gui_arrow_group.value = "group 2"
    assert calls[-1] == 2 * PERIOD


def test_a_static_rule_shows_no_phase_and_keeps_its_arrows(viewer):
    viewer.gui_policy.value = "baseline"
    node = viewer._nodes["arrows"]
    steps(viewer, 3)
    assert viewer._nodes["arrows"] is node  # not redrawn per step
    assert "phase" not in viewer.readout() and "phase" not in viewer.gui_readout.content
    viewer.gui_policy.value = "timed"
    steps(viewer, 1)
    assert "| phase | 4 / 40 |" in viewer.gui_readout.content


class _FakeClient:
    """Answers like the service for a timed map: zeros, and the period; records each time asked."""

    def __init__(self):
        self.times = []

    def velocities(self, map_id, positions, goals, time=None):
        self.times.append(time)
        return Velocities(np.zeros((len(positions), 2)), ["ok"] * len(positions), "learned", time, PERIOD)


def test_a_service_map_is_asked_at_the_episodes_step():
    from sim.episode import rollout

    world = World.for_scenario(parse_scenario(PLUS))
    client = _FakeClient()
    policy = ServicePolicy(world, client, "m1")
    assert policy.timed and policy_period(policy) is None  # not known before the first answer
    rollout(world, parse_scenario(PLUS | {"horizon": 5}), policy, seeds=[0])
    assert client.times == [0, 1, 2, 3, 4] and policy_period(policy) == PERIOD
    rule_arrows(policy, world, 0, step=17)
    assert client.times[-1] == 17
    policy(torch.zeros(1, 2, dtype=torch.float64), torch.zeros(1, dtype=torch.long))  # a caller without a step
    assert client.times[-1] is None
