"""Policies by name (model.policies): labels, the lookup order, and one error type."""

import pytest
import torch

from model.grnn import GRNN, GRNNConfig
from model.policies import PolicyError, policy_factory, policy_for
from model.policy import LearnedPolicy
from model.weights import ModelMeta, save
from sim.maps import parse_scenario
from sim.rules import BaselinePolicy, ExpertPolicy, NotARoadMapError
from sim.world import World

OPEN = {"version": 1, "name": "open", "width": 5, "height": 5, "obstacles": [],
        "groups": [{"start": [0.5, 0.5], "goal": [4.5, 4.5]}], "max_agents": 2, "horizon": 10}


def test_builtins_labels_and_directories(plus_world, tmp_path):
    assert policy_factory("baseline") == ("baseline", BaselinePolicy)
    assert policy_factory("rules=expert") == ("rules", ExpertPolicy)
    torch.manual_seed(0)
    directory = save(tmp_path / "m", GRNN(GRNNConfig(k=2)), ModelMeta(radius=0.3, v_max=0.2, method="test"))
    label, factory = policy_factory(f"mine={directory}")
    assert label == "mine" and isinstance(factory(plus_world), LearnedPolicy)
    with pytest.raises(PolicyError, match="use baseline, expert or a model directory"):
        policy_factory("magic")
    (directory / "model.safetensors").write_bytes(b"broken")
    with pytest.raises(PolicyError, match="model.safetensors"):
        policy_factory(str(directory))


def test_a_registry_names_models_never_paths(plus_world, tmp_path):
    net = GRNN(GRNNConfig(k=2))
    models = {"tiny": net}.get
    assert policy_for("tiny", plus_world, models).net is net
    save(tmp_path / "m", net, ModelMeta(radius=0.3, v_max=0.2, method="test"))
    for name in (str(tmp_path / "m"), "x=baseline"):
        with pytest.raises(PolicyError, match="'baseline', 'expert' or a registered model id"):
            policy_for(name, plus_world, models)


def test_the_expert_off_a_road_map(tmp_path):
    world = World.for_scenario(parse_scenario(OPEN))
    with pytest.raises(NotARoadMapError) as raised:
        policy_factory("expert")[1](world)  # the factory binds as the simulator's rule does
    with pytest.raises(PolicyError, match="road map") as wrapped:
        policy_for("expert", world)
    assert str(wrapped.value) == str(raised.value)
