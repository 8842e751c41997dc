"""Shared fixtures: a 6×6 plus-shaped road map (four 2×2 corner buildings, 20 free blocks)."""

import pytest
import torch

from model.grnn import GRNN, GRNNConfig
from sim.maps import parse_scenario
from sim.world import World

PLUS = {
    "version": 1, "name": "plus", "width": 6, "height": 6,
    "obstacles": [[0, 0, 2, 2], [4, 0, 6, 2], [0, 4, 2, 6], [4, 4, 6, 6]],
    "groups": [
        {"start": [0.5, 2.5], "goal": [5.5, 3.5]},
        {"start": [5.5, 3.5], "goal": [0.5, 2.5]},
        {"start": [3.5, 0.5], "goal": [2.5, 5.5]},
    ],
    "max_agents": 8, "horizon": 80,
}


@pytest.fixture(scope="session")
def plus_spec():
    return parse_scenario(PLUS)


@pytest.fixture
def plus_world(plus_spec):
    return World.for_scenario(plus_spec)


def _make_net(aggregate: str = "concat", k: int = 3, seed: int = 0, dtype=torch.float32) -> GRNN:
    torch.manual_seed(seed)
    return GRNN(GRNNConfig(k=k, aggregate=aggregate)).to(dtype)


@pytest.fixture
def make_net():
    """A seeded small GRNN (K = 3 keeps the per-block reference loop fast)."""
    return _make_net


@pytest.fixture(scope="module")
def plus_world_cached(plus_spec):
    """World and a loud learned policy, shared by hypothesis examples (built once per module)."""
    from model.grnn import fill_parameters, parameter_vector
    from model.policy import LearnedPolicy

    world = World.for_scenario(plus_spec)
    net = _make_net()
    fill_parameters(net, parameter_vector(net) * 20)
    return world, LearnedPolicy(world, net)
