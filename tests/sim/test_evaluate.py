"""Evaluation hides nothing (DESIGN §9): scored / unscored / non-finite counts, families, the new metrics."""

import math

import pytest
import torch

from sim.episode import rollout
from sim.evaluate import UNLABELLED, EvaluationError, evaluate, notes, report, summarise, table
from sim.maps import parse_scenario
from sim.metrics import NONFINITE, SCORED, UNSCORED, EpisodeMetrics, validation_scores
from sim.rules import BaselinePolicy
from sim.world import World

# A 6×6 crossing; 2·SD/v_max is about 50 steps, so a 20-step horizon leaves no agent eligible.
CROSS = {
    "version": 1, "name": "cross", "width": 6, "height": 6,
    "obstacles": [[0, 0, 2, 2], [4, 0, 6, 2], [0, 4, 2, 6], [4, 4, 6, 6]],
    "groups": [{"start": [0.5, 2.5], "goal": [5.5, 3.5]}, {"start": [5.5, 2.5], "goal": [0.5, 3.5]}],
    "max_agents": 4, "horizon": 120,
}


def _m(R0=0.5, Rinf=0.2, eligible=3, born=4, delivered=2, stuck=1, steps=500, time_ratio=1.5) -> EpisodeMetrics:
    return EpisodeMetrics(R0=R0, Rinf=Rinf, eligible=eligible, born=born, delivered=delivered, stuck=stuck,
                          time_ratio=time_ratio, collisions=0, min_separation=0.6, steps=steps)


UNSCORED_M = _m(R0=math.nan, Rinf=math.nan, eligible=0)
MINUS_INF_M = _m(R0=math.nan, Rinf=-math.inf)  # what an eligible agent at SD = inf gives (R_0 is 0·inf)


def test_status_of_an_episode():
    assert _m().status == SCORED and UNSCORED_M.status == UNSCORED and MINUS_INF_M.status == NONFINITE
    # Unscored is "no eligible agent", whatever the R fields hold.
    assert _m(eligible=0).status == UNSCORED


def test_delivered_per_1k_steps_and_stuck_share():
    m = _m(delivered=30, steps=600, stuck=6, born=48)
    assert m.delivered_per_1k == 50.0 and m.stuck_share == 0.125
    assert _m(born=0, stuck=0).stuck_share == 0.0
    s = summarise({"a": [m, _m(delivered=10, steps=500, stuck=0, born=10)]})
    assert s["delivered_per_1k"] == {"mean": 35.0, "std": 15.0, "n": 2}
    assert s["stuck_share"]["mean"] == 0.0625 and s["stuck_share"]["n"] == 2


def test_stuck_share_follows_the_stuck_window():
    # Agents that never move are stuck once the horizon is 100 steps past their birth, not before.
    still = {**CROSS, "max_agents": 2}
    for horizon, share in ((99, 0.0), (100, 1.0)):
        spec = parse_scenario(dict(still, horizon=horizon))
        world = World.for_scenario(spec)
        m = rollout(world, spec, lambda pos, gid: torch.zeros_like(pos), seeds=[0]).metrics[0]
        assert m.born == 2 and m.stuck_share == share


def test_summary_counts_every_episode_and_names_where_r_is_left_out():
    per = {"ok": [_m(R0=0.4), _m(R0=0.6)], "short": [UNSCORED_M, UNSCORED_M], "hole": [_m(R0=0.8), MINUS_INF_M]}
    s = summarise(per)
    assert (s["episodes"], s["episodes_scored"], s["episodes_unscored"], s["episodes_nonfinite"]) == (6, 3, 2, 1)
    assert s["unscored"] == {"short": 2} and s["nonfinite"] == {"hole": 1}
    assert s["R0"]["mean"] == pytest.approx(0.6) and s["R0"]["n"] == 3  # over scored episodes only
    assert s["Rinf"]["mean"] == pytest.approx(0.2) and math.isfinite(s["Rinf"]["std"])
    assert s["delivered"]["n"] == 6 and s["stuck_share"]["n"] == 6  # defined for every episode
    text = table({"il": s})
    assert "| il | 0.600 ± 0.163 |" in text and "| 3 of 6 |" in text
    assert "unscored (no eligible agent), left out of R_0 / R_∞: il 2 of 6 episodes (short ×2)" in text
    assert "R_∞ = −inf (an agent ended where SD is infinite), left out of R_0 / R_∞: il 1 of 6 episodes (hole ×1)" in text


def test_notes_merge_policies_that_agree_and_say_nothing_when_all_are_scored():
    same = summarise({"short": [UNSCORED_M], "ok": [_m()]})
    assert notes({"a": same, "b": same}) == [
        "unscored (no eligible agent), left out of R_0 / R_∞: each policy 1 of 2 episodes (short ×1)"]
    assert notes({"a": same, "b": summarise({"ok": [_m(), _m()]})}) == [
        "unscored (no eligible agent), left out of R_0 / R_∞: a 1 of 2 episodes (short ×1)"]
    assert notes({"a": summarise({"ok": [_m()]})}) == []


def test_validation_scores_count_unscored_and_minus_inf_apart():
    v = validation_scores([_m(R0=0.4, Rinf=0.1), UNSCORED_M, MINUS_INF_M, MINUS_INF_M])
    assert (v["unscored"], v["minus_inf"], v["nonfinite"]) == (1, 2, 3)
    assert v["R0"] == 0.4 and v["Rinf"] == 0.1


def _baseline(world):
    return BaselinePolicy(world)


def test_evaluate_keeps_unscored_episodes_and_groups_by_family():
    scenarios = [parse_scenario(d) for d in (
        dict(CROSS, name="r1", family="roads"), dict(CROSS, name="r2", family="roads", horizon=20),
        dict(CROSS, name="h1", family="hall"), dict(CROSS, name="plain"))]
    results = evaluate(scenarios, {"baseline": _baseline}, runs=2)
    assert list(results["families"]) == ["hall", "roads", UNLABELLED]
    assert results["scenario_families"] == {"r1": "roads", "r2": "roads", "h1": "hall", "plain": UNLABELLED}
    overall = results["policies"]["baseline"]
    assert overall["episodes"] == 8 and overall["episodes_unscored"] == 2 and overall["unscored"] == {"r2": 2}
    roads = results["families"]["roads"]["baseline"]
    assert (roads["scenarios"], roads["episodes"], roads["episodes_scored"]) == (2, 4, 2)
    assert results["families"][UNLABELLED]["baseline"]["episodes_scored"] == 2
    assert len(results["per_scenario"]["baseline"]["r2"]) == 2  # kept, with their NaN R
    assert all(math.isnan(run["R0"]) for run in results["per_scenario"]["baseline"]["r2"])
    text = report(results, by="family")
    assert text.index("family hall (1 scenario):") < text.index("family roads (2 scenarios):") \
        < text.index(f"family {UNLABELLED} (1 scenario):") < text.index("all families (4 scenarios):")
    assert text.count("baseline 2 of 4 episodes (r2 ×2)") == 1 and "baseline 2 of 8 episodes (r2 ×2)" in text
    assert report(results) == table(results["policies"])


def test_evaluate_refuses_repeated_scenario_names():
    spec = parse_scenario(CROSS)
    with pytest.raises(EvaluationError, match="repeated: cross"):
        evaluate([spec, spec], {"baseline": _baseline}, runs=1)
