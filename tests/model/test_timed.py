"""Timed rules (DESIGN §12): the phase input φ(t), its warm start from a static rule, its files,
and the simulator passing its step to a timed policy."""

import json
import math

import pytest
import torch

from model import GRNN, GRNNConfig, LearnedPolicy, ModelMeta, WeightsError, heading_responses, load, save
from model.grnn import MAX_PERIOD, PHASE, phase, with_period
from sim.episode import rollout

PERIOD = 40


def _loud_phase(net: GRNN, scale: float = 5.0, seed: int = 1) -> GRNN:
    """Random, large weights on φ's two input columns: a rule that changes over its cycle."""
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        w = net.rfu.layers[0].weight
        w[:, -PHASE:] = torch.randn(w.shape[0], PHASE, generator=gen, dtype=w.dtype) * scale
    return net


def test_phase_is_the_unit_circle_of_the_cycle():
    assert torch.allclose(phase(0, PERIOD), torch.tensor([1.0, 0.0], dtype=torch.float64))
    assert torch.allclose(phase(PERIOD / 4, PERIOD), torch.tensor([0.0, 1.0], dtype=torch.float64), atol=1e-12)
    steps = torch.tensor([[3, 3 + PERIOD], [3 + 10**9 * PERIOD, 7]])
    phi = phase(steps, PERIOD)
    assert phi.shape == (2, 2, 2)
    # Periodic exactly, also far out (t mod P first: no precision lost at a long-lived map's clock).
    assert torch.equal(phi[0, 0], phi[0, 1]) and torch.equal(phi[0, 0], phi[1, 0])
    assert not torch.equal(phi[0, 0], phi[1, 1])


@pytest.mark.parametrize("bad", [0, 1, MAX_PERIOD + 1, 2.5, True, "60"])
def test_period_must_be_a_whole_number_of_steps(bad):
    with pytest.raises(ValueError, match="period must be an integer number of steps"):
        GRNNConfig(period=bad)


def test_the_warm_start_answers_as_the_static_rule_at_every_step(plus_world, make_net):
    static = make_net()
    timed = with_period(static, PERIOD)
    assert timed.config == GRNNConfig(k=static.config.k, period=PERIOD)
    assert timed.rfu.layers[0].weight.shape[1] == static.rfu.layers[0].weight.shape[1] + PHASE
    _, want = heading_responses(plus_world, LearnedPolicy(plus_world, static))
    policy = LearnedPolicy(plus_world, timed)
    assert policy.timed and not LearnedPolicy(plus_world, static).timed
    for step in (0, 7, PERIOD // 2, PERIOD - 1, 10**9 + 3):
        assert torch.equal(heading_responses(plus_world, policy, step=step)[1], want)
    with pytest.raises(ValueError, match="already timed"):
        with_period(timed, PERIOD)


def test_a_timed_rule_changes_over_its_cycle_and_repeats(plus_world, make_net):
    policy = LearnedPolicy(plus_world, _loud_phase(with_period(make_net(), PERIOD)))
    field = {s: heading_responses(plus_world, policy, step=s)[1] for s in (0, PERIOD // 2, PERIOD, 2 * PERIOD + PERIOD // 2)}
    assert (field[0] - field[PERIOD // 2]).abs().max() > 1e-2
    assert torch.allclose(field[0], field[PERIOD], atol=1e-6)
    assert torch.allclose(field[PERIOD // 2], field[2 * PERIOD + PERIOD // 2], atol=1e-6)
    # Still the paper's clamp at every phase.
    assert (torch.linalg.vector_norm(field[PERIOD // 2], dim=-1) <= plus_world.v_max + 1e-12).all()


def test_a_timed_rule_needs_the_step_and_a_static_one_ignores_it(plus_world, make_net):
    timed = LearnedPolicy(plus_world, with_period(make_net(), PERIOD))
    with pytest.raises(ValueError, match=f"timed \\(period {PERIOD} steps\\): give the step"):
        heading_responses(plus_world, timed)
    static = LearnedPolicy(plus_world, make_net())
    assert torch.equal(heading_responses(plus_world, static, step=11)[1], heading_responses(plus_world, static)[1])


def test_one_step_per_agent_is_each_agents_own_phase(plus_world, make_net):
    policy = LearnedPolicy(plus_world, _loud_phase(with_period(make_net(), PERIOD)))
    pos = torch.tensor([[2.5, 2.5], [2.5, 2.5]], dtype=torch.float64)
    v_bar = torch.tensor([[0.2, 0.0], [0.2, 0.0]], dtype=torch.float64)
    both = policy.rule(pos, v_bar, step=torch.tensor([0, PERIOD // 2]))
    # float32 matmuls of another batch shape may round differently: equal to 1e-6, not bit for bit
    assert torch.allclose(both[0], policy.rule(pos[:1], v_bar[:1], step=0)[0], atol=1e-6)
    assert torch.allclose(both[1], policy.rule(pos[1:], v_bar[1:], step=PERIOD // 2)[0], atol=1e-6)
    assert (both[0] - both[1]).abs().max() > 1e-3


def test_static_files_are_unchanged_and_timed_files_record_the_period(tmp_path, plus_world, make_net):
    static = make_net()
    save(tmp_path / "static", static, ModelMeta(radius=0.3, v_max=0.2))
    side = json.loads((tmp_path / "static" / "model.json").read_text())
    assert set(side["architecture"]) == {"k", "aggregate", "hidden"}  # as every model saved before timed rules
    assert load(tmp_path / "static")[0].config.period is None

    timed = _loud_phase(with_period(static, PERIOD))
    save(tmp_path / "timed", timed, ModelMeta(radius=0.3, v_max=0.2))
    assert json.loads((tmp_path / "timed" / "model.json").read_text())["architecture"]["period"] == PERIOD
    back, _ = load(tmp_path / "timed")
    assert back.config.period == PERIOD
    a = heading_responses(plus_world, LearnedPolicy(plus_world, timed), step=13)[1]
    assert torch.equal(heading_responses(plus_world, LearnedPolicy(plus_world, back), step=13)[1], a)


def test_shipped_static_models_load_as_static():
    for name in ("models/rl", "models/il", "models/il_v1", "models/rl_from_il"):
        net, _ = load(name)
        assert not net.config.timed, name


def test_a_bad_period_in_a_sidecar_is_refused_by_name(tmp_path, make_net):
    save(tmp_path / "m", with_period(make_net(), PERIOD), ModelMeta(radius=0.3, v_max=0.2))
    side_path = tmp_path / "m" / "model.json"
    side = json.loads(side_path.read_text())
    side["architecture"]["period"] = 0
    side_path.write_text(json.dumps(side))
    with pytest.raises(WeightsError, match="architecture: period must be an integer"):
        load(tmp_path / "m")


def test_the_simulator_gives_a_timed_policy_its_step(plus_world, plus_spec):
    seen = []

    class Clocked:
        timed = True
        world = plus_world

        def __call__(self, positions, goal_ids, step):
            seen.append(step)
            return torch.zeros_like(positions)

    rollout(plus_world, plus_spec, Clocked(), seeds=[0, 1])
    assert seen == list(range(plus_spec.horizon))
    # A policy without ``timed`` is asked as always, with two arguments.
    calls = []
    rollout(plus_world, plus_spec, lambda pos, gid: calls.append(1) or torch.zeros_like(pos), seeds=[0])
    assert len(calls) == plus_spec.horizon


def test_a_timed_rule_in_a_rollout_differs_from_its_static_start(plus_world, plus_spec, make_net):
    static = make_net()
    fill = with_period(static, PERIOD)
    def run(net):
        m = rollout(plus_world, plus_spec, LearnedPolicy(plus_world, net), seeds=[0]).metrics[0]
        return m.R0, m.Rinf, m.born, m.delivered, m.collisions, m.min_separation

    same = run(fill)
    assert same == run(static)
    loud = run(_loud_phase(fill, 50.0))
    assert loud != same and loud[4] == 0


def test_es_candidates_of_a_timed_rule_run_batched(plus_world, plus_spec, make_net):
    from model.grnn import parameter_vector
    from model.training.rl import population_fitness

    net = with_period(make_net(), PERIOD)
    theta = parameter_vector(net)
    gen = torch.Generator().manual_seed(0)
    candidates = theta + 0.5 * torch.randn((4, len(theta)), generator=gen)
    fitness, metrics = population_fitness(net, plus_world, plus_spec, candidates, seed=3, alpha=1.0)
    assert fitness.shape == (4,) and len(metrics) == 4
    # Candidate 0 alone, through the unbatched policy, scores the same as in the batch.
    from model.grnn import fill_parameters
    single = GRNN(net.config)
    fill_parameters(single, candidates[0])
    alone = rollout(plus_world, plus_spec, LearnedPolicy(plus_world, single), seeds=[3]).metrics[0]
    # float32 rounding differs between batch shapes (as for static candidates): equal to 1e-6
    assert (alone.born, alone.delivered) == (metrics[0].born, metrics[0].delivered)
    assert math.isclose(alone.R0, metrics[0].R0, rel_tol=1e-6)


def test_the_shipped_timed_rule_changes_over_its_cycle(plus_world):
    net, meta = load("models/rl_timed")
    assert net.config.period == 60 and meta.method == "rl-es"
    policy = LearnedPolicy(plus_world, net)
    quarter = [heading_responses(plus_world, policy, step=s)[1] for s in (0, 15, 30, 45, 60)]
    assert max(float((quarter[0] - q).abs().max()) for q in quarter[1:4]) > 1e-2
    assert torch.allclose(quarter[0], quarter[4], atol=1e-6)
