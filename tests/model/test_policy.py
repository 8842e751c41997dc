"""LearnedPolicy: the policy interface, the speed limit, the off-grid fallback, rollouts."""

import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from model.grnn import parameter_vector, fill_parameters
from model.policy import LearnedPolicy
from sim.episode import EpisodeConfig, rollout
from sim.rules import BaselinePolicy


def _loud(net, scale=20.0):
    """Scale the weights up so raw RFU outputs exceed v_max and the clamp is exercised."""
    fill_parameters(net, parameter_vector(net) * scale)
    return net


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 7), st.floats(-1, 7)), min_size=1, max_size=30), st.integers(0, 2))
def test_speed_never_exceeds_v_max(plus_world_cached, points, goal):
    world, policy = plus_world_cached
    x = torch.tensor(points, dtype=torch.float64)
    v = policy(x, torch.full((len(points),), goal))
    assert v.dtype == torch.float64 and v.shape == x.shape
    assert torch.all(torch.linalg.vector_norm(v, dim=-1) <= world.v_max + 1e-12)


def test_off_the_block_grid_falls_back_to_the_baseline(plus_world, make_net):
    policy, base = LearnedPolicy(plus_world, _loud(make_net())), BaselinePolicy(plus_world)
    # Inside the four corner buildings and outside the map.
    x = torch.tensor([[0.5, 0.5], [5.2, 1.1], [1.0, 5.0], [4.5, 4.5], [-0.5, 3.0], [3.0, 6.5]], dtype=torch.float64)
    gid = torch.tensor([0, 1, 2, 0, 1, 2])
    assert torch.all(plus_world.grid.locate(x)[0] < 0)
    assert torch.allclose(policy(x, gid), base(x, gid), atol=1e-7)


def test_on_the_grid_it_is_the_rfu(plus_world, make_net):
    net = _loud(make_net())
    policy = LearnedPolicy(plus_world, net)
    x = torch.tensor([[2.3, 2.7], [0.4, 3.2], [3.9, 5.6]], dtype=torch.float64)
    gid = torch.tensor([0, 1, 2])
    v_bar = plus_world.graph.sp(x, gid, plus_world.v_max)
    with torch.no_grad():
        want = net.query(net.hidden_states(plus_world.grid), plus_world.grid.locate(x)[0],
                         (x - torch.floor(x) - 0.5).float(), v_bar.float(), v_max=plus_world.v_max)
    got = policy(x, gid)
    assert torch.allclose(got, want.double(), atol=1e-7)
    assert not torch.allclose(got, BaselinePolicy(plus_world)(x, gid), atol=1e-3)


def test_any_batch_shape_and_float64_nets(plus_world, make_net):
    x = torch.rand((3, 5, 2), dtype=torch.float64) * 6
    gid = torch.randint(3, (3, 5))
    v32 = LearnedPolicy(plus_world, make_net())(x, gid)
    v64 = LearnedPolicy(plus_world, make_net(dtype=torch.float64))(x, gid)
    assert v32.shape == (3, 5, 2) and v64.dtype == torch.float64
    assert torch.allclose(v32, v64, atol=1e-6)


def test_one_parameter_vector_per_environment(plus_world, make_net):
    net = make_net()
    theta = parameter_vector(net)
    vectors = theta + 0.5 * torch.randn((3, len(theta)), generator=torch.Generator().manual_seed(2))
    x = torch.rand((3, 7, 2), dtype=torch.float64, generator=torch.Generator().manual_seed(3)) * 6
    gid = torch.randint(3, (3, 7))
    batched = LearnedPolicy(plus_world, net, vectors)(x, gid)
    for e in range(3):
        fill_parameters(net, vectors[e])
        assert torch.allclose(batched[e], LearnedPolicy(plus_world, net)(x[e], gid[e]), atol=1e-6)


def test_refresh_picks_up_new_weights_and_training_still_has_grad(plus_world, make_net):
    net = make_net()
    policy = LearnedPolicy(plus_world, net)
    x, gid = torch.tensor([[2.5, 2.5]], dtype=torch.float64), torch.tensor([0])
    before = policy(x, gid)
    fill_parameters(net, parameter_vector(net) * 3)
    assert torch.equal(policy(x, gid), before)  # a snapshot until refreshed
    policy.refresh()
    assert not torch.equal(policy(x, gid), before)
    assert net.hidden_states(plus_world.grid).requires_grad  # the policy's inference mode stays local


def test_runs_inside_rollout(plus_world, plus_spec, make_net):
    policy = LearnedPolicy(plus_world, make_net())
    result = rollout(plus_world, plus_spec, policy, seeds=[0, 1], config=EpisodeConfig())
    assert len(result.metrics) == 2
    for m in result.metrics:
        assert m.collisions == 0 and m.born > 0


def test_rule_is_the_call_after_sp_and_stored_hidden_states_answer_the_same(plus_world, make_net):
    """What the service relies on: a policy rebuilt from its hidden states answers bit for bit alike."""
    net = _loud(make_net())
    policy = LearnedPolicy(plus_world, net)
    x = torch.rand((3, 7, 2), generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 6
    gid = torch.randint(3, (3, 7), generator=torch.Generator().manual_seed(1))
    v_bar = plus_world.graph.sp(x, gid, plus_world.v_max)
    assert torch.equal(policy.rule(x, v_bar), policy(x, gid))
    stored = LearnedPolicy(plus_world, net, hidden=torch.from_numpy(policy.hidden.numpy().copy()))
    assert torch.equal(stored.rule(x, v_bar), policy.rule(x, v_bar))
    block = plus_world.grid.locate(x)[0]
    assert torch.equal(stored.rule(x, v_bar, block), policy.rule(x, v_bar))


def test_hidden_states_of_another_shape_are_refused(plus_world, make_net):
    import pytest

    net = make_net()
    with pytest.raises(ValueError, match="do not fit"):
        LearnedPolicy(plus_world, net, hidden=torch.zeros((5, net.config.hidden)))
