"""Multi-scenario jobs, the size curriculum and the fitness that averages over scenarios (model.training.rl_jobs)."""

from collections import Counter
from types import SimpleNamespace

import pytest
import torch

from model.training.es import ESConfig
from model.training.rl import RLConfig, es_schedule, job_for
from model.training.rl_jobs import WORST, Stage, buckets, combine, default_curriculum, stage_at

FAMILIES = ("aisles", "corridors", "halls", "mixed", "roads", "rings", "rooms")
# Three sizes per family: small (16, 40 agents), medium (32, 120), large (64, 240).
SIZES = ((16, 40), (32, 120), (64, 240))
SET = [SimpleNamespace(name=f"{f}-{side}", family=f, width=side, height=side - 4, max_agents=n)
       for f in FAMILIES for side, n in SIZES]
CONFIG = RLConfig(iterations=100, scenarios_per_iteration=4, seed=3)


def _side(i):
    return max(SET[i].width, SET[i].height)


def test_default_curriculum_buckets_small_medium_large():
    stages = default_curriculum(100)
    assert [s.start for s in stages] == [0, 20, 40]
    assert buckets(SET, stages) == [0, 1, 2] * len(FAMILIES)
    assert [stage_at(stages, t) for t in (0, 19, 20, 39, 40, 99)] == [0, 0, 1, 1, 2, 2]
    # A map that is small but crowded goes to the bucket of its crowd.
    assert buckets([SimpleNamespace(width=16, height=16, max_agents=150)], stages) == [1]


def test_job_is_a_pure_function_of_seed_and_iteration():
    a, b = job_for(CONFIG, 5, SET, 0.3), job_for(CONFIG, 5, SET, 0.3)
    assert a == b and len(a.scenarios) == len(a.seeds) == 4
    assert job_for(CONFIG, 6, SET, 0.3) != a
    assert job_for(RLConfig(iterations=100, scenarios_per_iteration=4, seed=4), 5, SET, 0.3) != a


@pytest.mark.parametrize("t, sides", [(0, {16}), (14, {16}), (25, {16, 32}), (60, {16, 32, 64})])
def test_curriculum_stages_pick_the_right_buckets(t, sides):
    drawn = {_side(i) for k in range(t, t + 6) for i in job_for(CONFIG, k, SET, 0.0).scenarios}
    assert drawn == sides


def test_job_is_stratified_over_families_and_sizes():
    for t in range(40, 60):
        job = job_for(CONFIG, t, SET, 0.0)
        families = [SET[i].family for i in job.scenarios]
        assert len(set(families)) == 4  # four different families in one iteration
        assert {_side(i) for i in job.scenarios} == {16, 32, 64}  # every size once the last stage is open
        assert Counter(_side(i) for i in job.scenarios).most_common(1)[0][1] == 2
        assert len(set(job.seeds)) == 4
    # Over many iterations every family is drawn.
    seen = Counter(SET[i].family for t in range(40, 100) for i in job_for(CONFIG, t, SET, 0.0).scenarios)
    assert set(seen) == set(FAMILIES)


def test_without_any_scenario_in_the_open_stages_all_bucketed_ones_are_drawn():
    big = [s for s in SET if s.width == 64]
    assert {big[i].width for i in job_for(CONFIG, 0, big, 0.0).scenarios} == {64}
    with pytest.raises(ValueError, match="fits the curriculum"):
        job_for(RLConfig(iterations=10, curriculum=(Stage(0, 10, 10),)), 0, big, 0.0)
    with pytest.raises(ValueError, match="start at 0"):
        RLConfig(curriculum=(Stage(5),))


def test_fitness_is_the_mean_of_per_scenario_centred_ranks():
    rewards = torch.tensor([[0.9, 0.5, 0.1, 0.3],          # small map: large spread
                            [0.400, 0.401, 0.402, 0.403]],  # large map: tiny spread, equal vote
                           dtype=torch.float64)
    fitness, skipped = combine(rewards)
    assert skipped == []
    expected = (torch.tensor([0.5, 1 / 6, -0.5, -1 / 6]) + torch.tensor([-0.5, -1 / 6, 1 / 6, 0.5])) / 2
    assert torch.allclose(fitness, expected.double())
    # Invariant to a monotone transform of one scenario's rewards.
    assert torch.equal(combine(torch.stack([rewards[0] ** 3, rewards[1]]))[0], fitness)


def test_a_scenario_no_candidate_scores_is_skipped_and_reported():
    rewards = torch.tensor([[0.2, 0.8, WORST], [WORST] * 3, [0.5, 0.1, 0.3]], dtype=torch.float64)
    fitness, skipped = combine(rewards)
    assert skipped == [1]
    assert torch.allclose(fitness, combine(rewards[[0, 2]])[0])
    assert fitness[2] < fitness[0]  # a non-finite candidate ranks last where others score
    none, skipped = combine(torch.full((2, 3), WORST, dtype=torch.float64))
    assert skipped == [0, 1] and torch.equal(none, torch.zeros(3, dtype=torch.float64))


def test_schedules_reach_alpha_cap_and_the_lr_drop_within_the_run():
    from model.training.es import alpha_at, lr_at

    for n in (10, 300, 3000):
        es = es_schedule(n)
        assert alpha_at(es, n // 2) == pytest.approx(30.0) and alpha_at(es, n - 1) == 30.0
        assert alpha_at(es, n // 4) < 30.0
        assert lr_at(es, n - 1) == 2e-5 and lr_at(es, 0) == 2e-4
    assert RLConfig(iterations=400).es == es_schedule(400)
    explicit = ESConfig(population=4)
    assert RLConfig(es=explicit).es is explicit


def test_resolved_config_round_trips_through_its_dict():
    config = RLConfig(iterations=50, scenarios_per_iteration=3)
    again = RLConfig.from_dict(config.to_dict())
    assert again == config and again.curriculum == default_curriculum(50)
