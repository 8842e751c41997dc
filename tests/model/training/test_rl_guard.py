"""Training against the rule a run replaces (model.training.rl_guard): the guard's rollouts beside
the candidates and the weights they give the fitness."""

import pytest
import torch

from model.grnn import GRNN, GRNNConfig, parameter_vector, with_period
from model.training.es import ESConfig, ask
from model.training.rl import RLConfig, initial_state, population_fitness, run_iteration, job_for
from model.training.rl_guard import GuardedEvaluator, guard_vector, weights
from model.training.rl_jobs import WORST, combine
from model.weights import ModelMeta, save
from tests.model.training.test_rl import RING

META = ModelMeta(radius=0.3, v_max=0.2, method="rl-es")


def _saved(tmp_path, net, name="guard"):
    save(tmp_path / name, net, META)
    return str(tmp_path / name)


def test_a_scenario_behind_the_guard_weighs_one_plus_lambda():
    rewards = torch.tensor([[0.2, 0.4], [0.6, 0.8], [WORST, WORST], [0.1, 0.3]], dtype=torch.float64)
    guard = torch.tensor([0.5, 0.5, 0.1, WORST], dtype=torch.float64)
    # behind (0.3 < 0.5), ahead (0.7), no candidate scores but the guard does, the guard does not score
    assert weights(rewards, guard, 2.0).tolist() == [3.0, 1.0, 3.0, 1.0]
    fitness, skipped = combine(rewards, weights(rewards, guard, 2.0))
    assert skipped == [2]
    # ranks per scored row are [-0.5, 0.5]; weights 3, 1, 1 over rows 0, 1, 3
    assert fitness.tolist() == pytest.approx([-0.5, 0.5])
    unequal = torch.tensor([[0.2, 0.4], [0.8, 0.6]], dtype=torch.float64)
    assert combine(unequal, torch.tensor([3.0, 1.0]))[0].tolist() == pytest.approx([-0.25, 0.25])
    assert combine(unequal)[0].tolist() == pytest.approx([0.0, 0.0])


def test_a_static_guard_takes_the_timed_nets_shape_and_another_shape_is_refused(tmp_path):
    torch.manual_seed(0)
    static = GRNN(GRNNConfig(k=2))
    timed = with_period(static, 60)
    assert torch.equal(guard_vector(timed, _saved(tmp_path, static)), parameter_vector(timed))
    assert torch.equal(guard_vector(static, _saved(tmp_path, static)), parameter_vector(static))
    with pytest.raises(ValueError, match="another architecture"):
        guard_vector(GRNN(GRNNConfig(k=3)), _saved(tmp_path, static, "k2"))


def test_a_guarded_iteration_rolls_the_guard_out_on_the_jobs_seeds_and_leans_on_where_it_is_behind(
        tmp_path, plus_spec):
    torch.manual_seed(1)
    guard_net = GRNN(GRNNConfig(k=2))
    torch.manual_seed(0)
    net = GRNN(GRNNConfig(k=2))
    config = RLConfig(iterations=2, es=ESConfig(population=4, alpha_step=0.5, alpha_every=1), horizon=80,
                      scenarios_per_iteration=2, validation_runs=1, warm_steps=0, seed=7,
                      guard=_saved(tmp_path, guard_net), guard_weight=2.0)
    train_set = [plus_spec, RING]
    state = initial_state(net, train_set, config)
    before = state.es
    job = job_for(config, 0, train_set, before.alpha)
    evaluator = GuardedEvaluator(net, train_set, config, population_fitness)
    rewards, stats = evaluator(before, job)
    report = run_iteration(state, evaluator, train_set, config)
    guard = torch.tensor(report["guard_reward_per_scenario"], dtype=torch.float64)
    _, candidates = ask(before, config.es)
    assert torch.equal(evaluator.guard, parameter_vector(guard_net).to(evaluator.guard.dtype))
    for j, (index, seed) in enumerate(zip(job.scenarios, job.seeds)):  # the guard alone, same seed: same R_α
        alone, _ = population_fitness(net, evaluator.worlds[index], evaluator.scenarios[index],
                                      evaluator.guard[None].to(candidates.dtype), seed, job.alpha)
        assert float(alone[0]) == pytest.approx(float(guard[j]), rel=1e-9, abs=1e-12)  # batch-size rounding only
        assert torch.equal(rewards[j], population_fitness(net, evaluator.worlds[index], evaluator.scenarios[index],
                                                          candidates, seed, job.alpha)[0])
    w = weights(rewards, guard, 2.0)
    assert report["behind_guard"] == [j for j in range(len(w)) if w[j] > 1]
    assert rewards.shape == (2, 4) and stats["collisions"] == 0


def test_guard_weight_needs_a_guard_and_a_number():
    with pytest.raises(ValueError, match="needs a guard"):
        RLConfig(guard_weight=1.0)
    with pytest.raises(ValueError, match="finite number"):
        RLConfig(guard="models/rl", guard_weight=-1.0)
    assert RLConfig(guard="models/rl", guard_weight=2).guard_weight == 2
