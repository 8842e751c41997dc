"""ES training loop (model.training.rl): the reward, one iteration, resume, the Ray backend."""

import json

import numpy as np
import pytest
import torch

from model.grnn import GRNN, GRNNConfig, parameter_vector
from model.training.es import ESConfig
from model.training.rl import (
    WORST, InProcessEvaluator, RLConfig, job_for, load_checkpoint, output_hooks, population_fitness, reward,
    run_iteration, train, initial_state, Hooks,
)

TINY = RLConfig(iterations=3, es=ESConfig(population=4, alpha_step=0.5, alpha_every=1), horizon=80,
                validate_every=2, validation_runs=1, checkpoint_every=1, warm_steps=0, seed=7)


def _net(seed=0):
    torch.manual_seed(seed)
    return GRNN(GRNNConfig(k=2))


def test_reward_is_the_mean_at_alpha_zero_and_tends_to_the_min():
    f = np.array([0.9, 0.2, 0.7, 1.0, 0.5])
    assert reward(f, 0.0) == pytest.approx(f.mean())
    assert reward(f, 200.0) == pytest.approx(f.min(), abs=1e-6)
    assert f.min() < reward(f, 5.0) < f.mean()
    assert reward(np.array([]), 0.0) == WORST  # no eligible agent ranks last, never NaN
    assert reward(np.array([0.5, -np.inf]), 1.0) == WORST


def test_job_is_a_pure_function_of_seed_and_iteration():
    a, b = job_for(TINY, 5, 10, 0.3), job_for(TINY, 5, 10, 0.3)
    assert a == b and 0 <= a.scenario < 10
    assert job_for(TINY, 6, 10, 0.3) != a


def test_population_fitness_does_not_depend_on_how_the_population_is_split(plus_spec, plus_world):
    """What the Ray backend relies on: any share of the candidates scores as in the whole batch."""
    net = _net()
    theta = parameter_vector(net)
    candidates = theta + 0.3 * torch.randn(3, theta.numel(), generator=torch.Generator().manual_seed(1))
    whole, metrics = population_fitness(net, plus_world, plus_spec, candidates, seed=11, alpha=0.0)
    head, _ = population_fitness(net, plus_world, plus_spec, candidates[:1], seed=11, alpha=0.0)
    tail, _ = population_fitness(net, plus_world, plus_spec, candidates[1:], seed=11, alpha=0.0)
    assert torch.equal(torch.cat([head, tail]), whole)
    assert whole.tolist() == [m.R0 for m in metrics] and len(set(whole.tolist())) == 3


def test_iteration_steps_theta_and_advances_the_schedules(plus_spec):
    net = _net()
    state = initial_state(net, [plus_spec], TINY)
    theta0 = state.es.theta.clone()
    report = run_iteration(state, InProcessEvaluator(net, [plus_spec], TINY), 1, TINY)
    assert state.es.iteration == 1 and state.es.alpha == 0.5
    assert report["nonfinite"] == 0 and 0 <= report["reward_mean"] <= 1 and report["collisions"] == 0
    assert not torch.equal(state.es.theta, theta0)


def test_checkpoint_resume_continues_bit_identically(tmp_path, plus_spec):
    """A run killed after iteration 2 and resumed ends where an uninterrupted run ends."""
    whole = train(_net(), [plus_spec], [plus_spec], TINY, reference=False)

    class Kill(Exception):
        pass

    def die_at_two(state, report):
        if state.es.iteration == 2:
            raise Kill

    net = _net()
    with pytest.raises(Kill):
        train(net, [plus_spec], [plus_spec], TINY, reference=False,
              hooks=Hooks(on_iteration=[*output_hooks(tmp_path, TINY, net, "plus", 0.3, 0.2), die_at_two]))
    state, config, architecture = load_checkpoint(tmp_path / "checkpoint")
    assert state.es.iteration == 2 and config == TINY and architecture == net.config
    resumed = train(GRNN(architecture), [plus_spec], [plus_spec], config, state=state, reference=False)
    assert torch.equal(resumed.es.theta, whole.es.theta)
    assert [h["reward_mean"] for h in resumed.history] == [h["reward_mean"] for h in whole.history]
    assert [v["iteration"] for v in resumed.validation] == [0, 2, 3]
    saved = json.loads((tmp_path / "model.json").read_text())
    assert saved["training"]["method"] == "rl-es" and (tmp_path / "rl_convergence.png").stat().st_size > 1000


def test_ray_backend_gives_the_in_process_update():
    ray = pytest.importorskip("ray")
    from model.training.rl_ray import RayEvaluator
    from tests.model.conftest import PLUS
    from sim.maps import parse_scenario

    spec = parse_scenario(PLUS)
    config = RLConfig(iterations=2, es=ESConfig(population=4, alpha_step=0.5, alpha_every=1), horizon=60,
                      validate_every=10, validation_runs=1, warm_steps=0, seed=3)
    local = train(_net(), [spec], [spec], config, reference=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False,
             object_store_memory=80 * 1024 * 1024)
    try:
        net = _net()
        evaluator = RayEvaluator(net, [spec], config, workers=2)
        remote = train(net, [spec], [spec], config, evaluator=evaluator, reference=False)
        evaluator.close()
    finally:
        ray.shutdown()
    assert torch.equal(remote.es.theta, local.es.theta)
    assert [h["reward_mean"] for h in remote.history] == [h["reward_mean"] for h in local.history]
