"""DAgger's data (model/training/demos.py): the state recorder, collect, the reservoir; on the 6×6 plus road map."""

import torch

from model.training.demos import SAMPLE_BYTES, DemoSet, Samples, StateRecorder, collect
from sim.rules import ExpertPolicy


def _samples(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    return Samples(torch.randint(20, (n,), generator=g), torch.rand((n, 2), generator=g),
                   torch.rand((n, 2), generator=g), torch.rand((n, 2), generator=g))


def test_recorder_labels_alive_on_grid_states_with_the_expert_every_nth_step(plus_world):
    expert = ExpertPolicy(plus_world)
    recorder = StateRecorder(plus_world, expert, every=2)
    g = torch.Generator().manual_seed(0)
    steps = [(torch.rand((2, 5, 2), generator=g, dtype=torch.float64) * 6, torch.randint(3, (2, 5), generator=g),
              torch.rand((2, 5), generator=g) < 0.8) for _ in range(3)]
    for pos, gid, alive in steps:
        recorder(pos, gid, alive)
    want = []
    for pos, gid, alive in steps[::2]:  # steps 0 and 2
        keep = alive & (plus_world.grid.locate(pos)[0] >= 0)
        x, goal = pos[keep], gid[keep]
        want.append((x, plus_world.graph.sp(x, goal, plus_world.v_max), expert(x, goal)))
    got = recorder.samples()
    x = torch.cat([w[0] for w in want])
    assert len(got) == len(x) > 0
    assert torch.equal(got.block, plus_world.grid.locate(x)[0])
    assert torch.allclose(got.offset.double(), x - torch.floor(x) - 0.5, atol=1e-6)
    assert torch.allclose(got.v_bar.double(), torch.cat([w[1] for w in want]), atol=1e-6)
    assert torch.allclose(got.target.double(), torch.cat([w[2] for w in want]), atol=1e-6)


def test_collect_rolls_out_the_given_policy(plus_spec):
    samples, result, world = collect(plus_spec, lambda w, e: e, [0, 1], every=3, horizon=40)
    assert len(samples) > 0 and len(result.metrics) == 2 and world.spec.horizon == 40
    assert torch.all(torch.linalg.vector_norm(samples.target, dim=-1) <= world.v_max + 1e-6)


def test_reservoir_is_bounded_and_keeps_counting(plus_spec):
    data, g = DemoSet(capacity=100), torch.Generator().manual_seed(0)
    m = data.map_index(plus_spec)
    assert data.map_index(plus_spec) == m  # registered once
    data.add(m, _samples(70), g)
    data.add(m, _samples(500, seed=1), g)
    assert len(data) == 100 and data.seen == 570 and data.nbytes == 100 * SAMPLE_BYTES
    # Roughly uniform over everything offered: most slots now hold samples of the second batch.
    first = _samples(70).v_bar
    kept_first = (data.v_bar.unsqueeze(1) == first.unsqueeze(0)).all(-1).any(1).sum()
    assert 2 <= kept_first <= 30  # expected 70/570·100 ≈ 12
    back = DemoSet.from_state_dict(data.state_dict())
    assert back.seen == 570 and torch.equal(back.target, data.target) and back.grids[0].count == 20
