"""GRNN (DESIGN §6): shapes, batched code against plain per-block / per-agent loops, ES batching."""

import copy

import pytest
import torch

from model.grnn import GRNN, GRNNConfig, batch_parameters, fill_parameters, parameter_count, parameter_vector

AGGREGATES = ["concat", "sum"]


def _ref_mlp(mlp, x, relu_last):
    """One input vector through an MLP, written out as W x + b."""
    last = len(mlp.layers) - 1
    for i, layer in enumerate(mlp.layers):
        x = layer.weight @ x + layer.bias
        if i < last or relu_last:
            x = torch.clamp(x, min=0)
    return x


def _loop_hidden(net, grid):
    """h^K block by block, neighbour by neighbour: the equation read literally."""
    hid = net.config.hidden
    centres = torch.tensor(grid.centres, dtype=torch.float32)
    h = torch.zeros(grid.count, hid)
    for _ in range(net.config.k):
        new = []
        for i in range(grid.count):
            messages = []
            for slot in range(4):
                j = int(grid.neighbours[i, slot])
                if j < 0:
                    if net.config.aggregate == "concat":
                        messages.append(torch.zeros(hid))
                    continue
                messages.append(_ref_mlp(net.econv, torch.cat([centres[i] - centres[j], h[j]]), False))
            if net.config.aggregate == "concat":
                agg = torch.cat(messages)
            else:
                agg = torch.stack(messages).sum(0) if messages else torch.zeros(hid)
            new.append(_ref_mlp(net.update_net, torch.cat([h[i], agg]), True))
        h = torch.stack(new)
    return h


def _loop_query(net, hidden, blocks, offsets, v_bar, v_max):
    out = []
    for b, o, vb in zip(blocks.tolist(), offsets, v_bar):
        v = vb if b < 0 else _ref_mlp(net.rfu, torch.cat([hidden[b], o, vb]), False)
        out.append(v / max(1.0, (float(torch.linalg.vector_norm(v)) + 1e-9) / v_max))
    return torch.stack(out)


def _agents(world, n, seed=0, dtype=torch.float32):
    g = torch.Generator().manual_seed(seed)
    x = torch.rand((n, 2), generator=g, dtype=torch.float64) * 6
    gid = torch.randint(len(world.goals), (n,), generator=g)
    v_bar = world.graph.sp(x, gid, world.v_max)
    block = world.grid.locate(x)[0]
    return x, block, (x - torch.floor(x) - 0.5).to(dtype), v_bar.to(dtype)


def test_parameter_count_matches_the_paper_sizes():
    # EConv 34→32→32→32, H (32+4·32 | 32+32)→32→32, RFU 36→32→32→16→2.
    econv, rfu = 34 * 32 + 32 + 2 * (32 * 32 + 32), 36 * 32 + 32 + 32 * 32 + 32 + 32 * 16 + 16 + 16 * 2 + 2
    assert parameter_count(GRNN()) == econv + (160 * 32 + 32 + 32 * 32 + 32) + rfu == 12242
    assert parameter_count(GRNN(GRNNConfig(aggregate="sum"))) == econv + (64 * 32 + 32 + 32 * 32 + 32) + rfu


@pytest.mark.parametrize("aggregate", AGGREGATES)
def test_shapes_at_every_stage(plus_world, aggregate, make_net):
    grid, net = plus_world.grid, make_net(aggregate)
    assert grid.count == 20
    centres = torch.tensor(grid.centres, dtype=torch.float32)
    neighbours = torch.tensor(grid.neighbours)
    h = torch.zeros(20, 32)
    m = net.message(centres, neighbours, h)
    assert m.shape == (20, 4, 32)
    assert torch.all(m[neighbours < 0] == 0)  # absent neighbours send nothing
    a = net.aggregate(m)
    assert a.shape == ((20, 128) if aggregate == "concat" else (20, 32))
    assert net.update(h, a).shape == (20, 32)
    hidden = net.hidden_states(grid)
    assert hidden.shape == (20, 32) and torch.all(hidden >= 0)  # H ends in a ReLU
    blocks = torch.tensor([[0, 5, -1], [19, 3, 7]])
    v = net.query(hidden, blocks, torch.zeros(2, 3, 2), torch.full((2, 3, 2), 0.1), v_max=0.2)
    assert v.shape == (2, 3, 2)


@pytest.mark.parametrize("aggregate", AGGREGATES)
def test_batched_hidden_states_equal_the_per_block_loop(plus_world, aggregate, make_net):
    net = make_net(aggregate, k=3)
    with torch.no_grad():
        assert torch.allclose(net.hidden_states(plus_world.grid), _loop_hidden(net, plus_world.grid), atol=1e-6)


@pytest.mark.parametrize("aggregate", AGGREGATES)
def test_batched_query_equals_the_per_agent_loop(plus_world, aggregate, make_net):
    net = make_net(aggregate)
    x, block, off, v_bar = _agents(plus_world, 64)
    assert (block < 0).any() and (block >= 0).any()  # both branches exercised
    with torch.no_grad():
        hidden = net.hidden_states(plus_world.grid)
        got = net.query(hidden, block, off, v_bar, v_max=0.2)
        want = _loop_query(net, hidden, block, off, v_bar, 0.2)
    assert torch.allclose(got, want, atol=1e-6)


@pytest.mark.parametrize("aggregate", AGGREGATES)
def test_p_parameter_vectors_at_once_equal_p_separate_nets(plus_world, aggregate, make_net):
    net = make_net(aggregate)
    theta = parameter_vector(net)
    g = torch.Generator().manual_seed(1)
    vectors = theta + 0.3 * torch.randn((4, len(theta)), generator=g)
    agents = [_agents(plus_world, 30, seed=s) for s in range(4)]
    block = torch.stack([a[1] for a in agents])
    off, v_bar = torch.stack([a[2] for a in agents]), torch.stack([a[3] for a in agents])
    with torch.no_grad():
        weights = batch_parameters(net, vectors)
        hidden = net.hidden_states(plus_world.grid, weights)  # [P, B, 32]
        got = net.query(hidden, block, off, v_bar, v_max=0.2, weights=weights)  # [P, N, 2]
        one = copy.deepcopy(net)
        for p in range(4):
            fill_parameters(one, vectors[p])
            h_p = one.hidden_states(plus_world.grid)
            assert torch.allclose(hidden[p], h_p, atol=1e-5)
            assert torch.allclose(got[p], one.query(h_p, block[p], off[p], v_bar[p], v_max=0.2), atol=1e-6)


def test_parameter_vector_round_trip_and_size_check(make_net):
    a, b = make_net(seed=0), make_net(seed=1)
    fill_parameters(b, parameter_vector(a))
    assert torch.equal(parameter_vector(a), parameter_vector(b))
    with pytest.raises(ValueError, match="needs"):
        fill_parameters(b, torch.zeros(5))
    with pytest.raises(ValueError, match="needs"):
        batch_parameters(b, torch.zeros(2, 5))


def test_gradients_reach_every_parameter(plus_world, make_net):
    net = make_net()
    x, block, off, v_bar = _agents(plus_world, 64)
    v = net.query(net.hidden_states(plus_world.grid), block, off, v_bar, v_max=10.0)  # no clamp in play
    v.square().sum().backward()
    for name, p in net.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name


def test_hidden_states_see_exactly_k_hops(plus_world, make_net):
    """h^K of a block depends on blocks up to K hops away and no further."""
    net, grid = make_net(k=2), plus_world.grid
    # Arm tip (0, 2) of the west arm and the east arm tip (5, 3): 5+ hops apart.
    far, near = int(grid.index[5, 3]), int(grid.index[0, 2])
    # Gradient of the far block's state w.r.t. a near block's state flows only within K hops.
    centres = torch.tensor(grid.centres, dtype=torch.float32)
    neighbours = torch.tensor(grid.neighbours)
    h0 = torch.zeros(grid.count, 32, requires_grad=True)
    h1 = net.update(h0, net.aggregate(net.message(centres, neighbours, h0)))
    h2 = net.update(h1, net.aggregate(net.message(centres, neighbours, h1)))
    (grad,) = torch.autograd.grad(h2[far].sum(), h0)
    assert grad[near].abs().sum() == 0
    assert grad[int(grid.index[4, 3])].abs().sum() > 0


def test_config_is_frozen_keyword_only_and_validated():
    with pytest.raises(TypeError):
        GRNNConfig(4)
    for bad in ({"k": 0}, {"k": 2.5}, {"aggregate": "max"}, {"hidden": 0}):
        with pytest.raises(ValueError):
            GRNNConfig(**bad)
    with pytest.raises(AttributeError):
        GRNNConfig().k = 3
