"""ES training loop (model.training.rl): the reward, one iteration, resume, the Ray backend."""

import json

import numpy as np
import pytest
import torch

from model.grnn import GRNN, GRNNConfig, parameter_vector
from model.training.es import ESConfig
from model.training.checkpoints import read_checkpoint, write_checkpoint
from model.training.rl import (
    WORST, InProcessEvaluator, RLConfig, population_fitness, reward, run_iteration, train, initial_state, Hooks,
)
from model.training.rl_files import CheckpointFormatError, load_checkpoint, output_hooks
from model.training.selection import behind
from model.weights import load
from sim.maps import parse_scenario
from tests.model.conftest import PLUS

TINY = RLConfig(iterations=3, es=ESConfig(population=4, alpha_step=0.5, alpha_every=1), horizon=80,
                scenarios_per_iteration=2, validate_every=2, validation_runs=1, checkpoint_every=1, warm_steps=0, seed=7)


# A second tiny scenario of another family, so that jobs mix scenarios.
RING = parse_scenario({**PLUS, "name": "plus-b", "family": "rings", "max_agents": 6,
                       "groups": [PLUS["groups"][1], PLUS["groups"][2]]})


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
    report = run_iteration(state, InProcessEvaluator(net, [plus_spec], TINY), [plus_spec], TINY)
    assert state.es.iteration == 1 and state.es.alpha == 0.5
    assert report["nonfinite"] == 0 and 0 <= report["reward_mean"] <= 1 and report["collisions"] == 0
    assert len(report["scenarios"]) == TINY.scenarios_per_iteration and report["skipped"] == []
    assert not torch.equal(state.es.theta, theta0)


def test_iteration_reports_a_scenario_no_candidate_scores(plus_spec):
    """A scenario without an eligible agent (horizon 1) is skipped with a note, the other still steps θ."""
    config = RLConfig(iterations=2, es=ESConfig(population=4), scenarios_per_iteration=2, horizon=None,
                      validation_runs=1, warm_steps=0, seed=1)
    dead = parse_scenario({**PLUS, "name": "dead", "family": "rings", "horizon": 1})
    net = _net()
    state = initial_state(net, [plus_spec, dead], config)
    theta0 = state.es.theta.clone()
    report = run_iteration(state, InProcessEvaluator(net, [plus_spec, dead], config), [plus_spec, dead], config)
    assert sorted(report["scenarios"]) == ["dead", "plus"] and report["skipped"] == ["dead"]
    assert "1 of 2 scenarios skipped" in report["note"] and report["nonfinite"] == 4
    assert not torch.equal(state.es.theta, theta0)

class _Stop(Exception):
    pass


def _stopped_at(iteration, net, train_set, validation, config, out):
    """Train with the run-directory hooks into ``out`` and stop the run once ``iteration`` is done."""
    def stop(state, report):
        if state.es.iteration == iteration:
            raise _Stop

    with pytest.raises(_Stop):
        train(net, train_set, validation, config, reference=False,
              hooks=Hooks(on_iteration=[*output_hooks(out, config, net, "plus", 0.3, 0.2), stop]))


def test_checkpoint_resume_continues_bit_identically(tmp_path, plus_spec):
    """A run killed after iteration 2 and resumed ends where an uninterrupted run ends."""
    whole = train(_net(), [plus_spec, RING], [plus_spec], TINY, reference=False)

    net = _net()
    _stopped_at(2, net, [plus_spec, RING], [plus_spec], TINY, tmp_path)
    state, config, architecture = load_checkpoint(tmp_path / "checkpoint")
    assert state.es.iteration == 2 and config == TINY and architecture == net.config
    resumed = train(GRNN(architecture), [plus_spec, RING], [plus_spec], config, state=state, reference=False,
                    hooks=Hooks(on_iteration=output_hooks(tmp_path, TINY, net, "plus", 0.3, 0.2)))
    assert torch.equal(resumed.es.theta, whole.es.theta)
    assert resumed.best == whole.best and torch.equal(resumed.best_theta, whole.best_theta)
    assert [h["scenarios"] for h in resumed.history] == [h["scenarios"] for h in whole.history]
    assert [h["reward_mean"] for h in resumed.history] == [h["reward_mean"] for h in whole.history]
    assert [v["iteration"] for v in resumed.validation] == [0, 2, 3]
    saved = json.loads((tmp_path / "model.json").read_text())
    assert saved["training"]["method"] == "rl-es" and (tmp_path / "rl_convergence.png").stat().st_size > 1000
    # The directory ships the selected θ (best validation), in best/ too; the checkpoint keeps the last.
    history = json.loads((tmp_path / "history.json").read_text())
    assert history["best"] == whole.best and "no baseline" in whole.best["reason"]
    shipped = parameter_vector(load(tmp_path)[0])
    assert torch.equal(shipped, parameter_vector(load(tmp_path / "best")[0]))
    assert torch.equal(shipped, whole.best_theta.to(shipped.dtype))
    assert saved["metrics"]["validated_at"] == whole.best["iteration"]


def test_a_validation_is_written_at_once_not_at_the_next_checkpoint(tmp_path, plus_spec):
    """Stopped one iteration after a validation, long before a checkpoint is due, the directory
    has that score in history.json and ships the θ it selected."""
    config = RLConfig(**{**TINY.__dict__, "iterations": 5, "checkpoint_every": 100})

    _stopped_at(3, _net(), [plus_spec, RING], [plus_spec], config, tmp_path)
    history = json.loads((tmp_path / "history.json").read_text())
    assert [v["iteration"] for v in history["validation"]] == [0, 2]
    assert json.loads((tmp_path / "model.json").read_text())["metrics"]["validated_at"] == history["best"]["iteration"]
    state, _, _ = load_checkpoint(tmp_path / "checkpoint")
    assert state.es.iteration == 3 and [v["iteration"] for v in state.validation] == [0, 2]


def test_a_checkpoint_of_the_one_scenario_loop_is_refused(tmp_path, plus_spec):
    train(_net(), [plus_spec], [plus_spec], RLConfig(**{**TINY.__dict__, "iterations": 1}), reference=False,
          hooks=Hooks(on_iteration=output_hooks(tmp_path, TINY, _net(), "plus", 0.3, 0.2)))
    payload = read_checkpoint(tmp_path / "checkpoint")
    del payload["format"], payload["best"]
    write_checkpoint(tmp_path / "checkpoint", 1, payload)
    with pytest.raises(CheckpointFormatError, match="format 1.*start a new run"):
        load_checkpoint(tmp_path / "checkpoint")
    load(tmp_path)  # its weights still load


@pytest.mark.parametrize("init", ["pass-through", "random"])
def test_rl_never_builds_the_expert(monkeypatch, tmp_path, plus_spec, init):
    import sim.rules

    def refuse(*args, **kwargs):
        raise AssertionError("RL built the expert")

    monkeypatch.setattr(sim.rules.ExpertPolicy, "__init__", refuse)
    monkeypatch.setattr(sim.rules.ExpertPolicy, "__call__", refuse, raising=False)
    config = RLConfig(**{**TINY.__dict__, "iterations": 2, "init": init, "warm_steps": 3})
    net = _net()
    state = train(net, [plus_spec, RING], [plus_spec], config,
                  hooks=Hooks(on_iteration=output_hooks(tmp_path, config, net, "plus", 0.3, 0.2)))
    assert set(state.reference) == {"baseline"} and state.best["passes_do_no_harm"] in (True, False)
    assert "do no harm" in state.best["reason"] or "no validation passes" in state.best["reason"]


def test_ray_backend_gives_the_in_process_update():
    ray = pytest.importorskip("ray")
    from model.training.rl_ray import RayEvaluator
    spec = parse_scenario(PLUS)
    config = RLConfig(iterations=2, es=ESConfig(population=4, alpha_step=0.5, alpha_every=1), horizon=60,
                      scenarios_per_iteration=2, validate_every=10, validation_runs=1, warm_steps=0, seed=3)
    local = train(_net(), [spec, RING], [spec], config, reference=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False,
             object_store_memory=80 * 1024 * 1024)
    try:
        net = _net()
        evaluator = RayEvaluator(net, [spec, RING], config, workers=2)
        remote = train(net, [spec, RING], [spec], config, evaluator=evaluator, reference=False)
        evaluator.close()
    finally:
        ray.shutdown()
    assert torch.equal(remote.es.theta, local.es.theta)
    assert [h["reward_mean"] for h in remote.history] == [h["reward_mean"] for h in local.history]
    assert [h["reward_per_scenario"] for h in remote.history] == [h["reward_per_scenario"] for h in local.history]
    assert all(sorted(h["scenarios"]) == ["plus", "plus-b"] for h in local.history)


def test_a_guard_is_scored_on_the_validation_episodes_and_judges_the_selection(tmp_path, plus_spec):
    """The guard rule is scored once, on the episodes θ is validated on: a guard that is θ₀ itself
    scores what validation 0 scores, so validation 0 passes the guard whatever follows."""
    from model.weights import ModelMeta, save

    save(tmp_path / "guard", _net(), ModelMeta(radius=0.3, v_max=0.2, method="rl-es"))
    config = RLConfig(**{**TINY.__dict__, "guard": str(tmp_path / "guard")})
    state = train(_net(), [plus_spec, RING], [plus_spec, RING], config)
    guard = state.reference["guard"]
    assert guard["model"] == str(tmp_path / "guard") and set(state.reference) == {"baseline", "guard"}
    assert [(p["name"], p["family"]) for p in guard["per_scenario"]] == [("plus", ""), ("plus-b", "rings")]
    for g, v in zip(guard["per_scenario"], state.validation[0]["per_scenario"], strict=True):
        assert g["name"] == v["name"] and (g["R0"], g["Rinf"]) == pytest.approx((v["R0"], v["Rinf"]))
    assert "passes_guard" in state.best and "behind" in state.best
    passing = [v for v in state.validation if not behind(v["per_scenario"], guard["per_scenario"])]
    assert state.validation[0] in passing
    if state.best["passes_guard"]:
        assert state.best["Rinf"] == max(v["Rinf"] for v in passing)
