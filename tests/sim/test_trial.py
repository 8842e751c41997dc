"""A site trial (sim.trial, ``traffic-rules choose``): the choice per map and its honest score."""

import json
import math

import pytest

from sim.evaluate import EvaluationError, evaluate
from sim.maps import parse_scenario
from sim.rules import BaselinePolicy
from sim.trial import choose, compose
from tests.sim.test_evaluate import CROSS, _m


def _result(seed, runs, per):
    """An evaluate-format result of ``per = {policy: {scenario: [R_∞ per run]}}``."""
    scenarios = list(next(iter(per.values())))
    return {"scenarios": scenarios, "scenario_families": {s: s.split("-")[0] for s in scenarios},
            "runs": runs, "seed": seed,
            "per_scenario": {p: {s: [_m(Rinf=r).as_dict() for r in rs] for s, rs in sc.items()} for p, sc in per.items()}}


TRIAL = _result(100_000, 2, {"a": {"rooms-0": [0.4, 0.6], "rooms-1": [0.1, 0.1], "halls-0": [math.nan, math.nan]},
                             "b": {"rooms-0": [0.5, 0.5], "rooms-1": [0.3, math.nan], "halls-0": [0.9, 0.9]},
                             "c": {"rooms-0": [0.2, 0.2], "rooms-1": [0.2, 0.2], "halls-0": [math.nan, math.nan]}})


def test_the_best_trial_mean_wins_ties_go_first_and_nan_never_wins():
    choice = choose(TRIAL, ["a", "b", "c"])
    assert {s: c["chosen"] for s, c in choice.items()} == {"rooms-0": "a", "rooms-1": "b", "halls-0": "b"}
    assert choice["rooms-1"]["Rinf"] == {"a": 0.1, "b": 0.3, "c": 0.2}  # the unscored run is left out of b's mean
    assert choose(TRIAL, ["c", "a"])["halls-0"]["chosen"] == "c"  # none scored: the first
    with pytest.raises(EvaluationError, match="did not evaluate d"):
        choose(TRIAL, ["a", "d"])
    # A margin keeps the earlier pick unless a later one is clearly better: b's 0.3 over a's 0.1 is
    # more than 0.15 (b wins), c's 0.2 over a's 0.1 on rooms-1 would not be.
    assert {s: c["chosen"] for s, c in choose(TRIAL, ["a", "b"], margin=0.15).items()} == {
        "rooms-0": "a", "rooms-1": "b", "halls-0": "b"}
    assert choose(TRIAL, ["a", "c"], margin=0.15)["rooms-1"]["chosen"] == "a"
    assert choose(TRIAL, ["a", "c"])["rooms-1"]["chosen"] == "c"
    with pytest.raises(EvaluationError, match="margin must be"):
        choose(TRIAL, ["a", "b"], margin=-1)


def test_the_composed_policy_plays_the_chosen_rules_episodes_on_unseen_seeds():
    evaluation = _result(0, 3, {"a": {"rooms-0": [0.7, 0.7, 0.7], "rooms-1": [0.0, 0.0, 0.0], "halls-0": [0.1] * 3},
                                "b": {"rooms-0": [0.1, 0.1, 0.1], "rooms-1": [0.6, 0.6, 0.6], "halls-0": [0.2] * 3}})
    composed = compose(evaluation, TRIAL, choose(TRIAL, ["a", "b"]), "trial")
    assert composed["choice"] == {"rooms-0": "a", "rooms-1": "b", "halls-0": "b"}
    assert composed["per_scenario"]["trial"]["rooms-1"] == evaluation["per_scenario"]["b"]["rooms-1"]
    assert composed["policies"]["trial"]["Rinf"]["mean"] == pytest.approx((0.7 + 0.6 + 0.2) / 3)
    assert composed["families"]["rooms"]["trial"]["Rinf"]["mean"] == pytest.approx(0.65)
    assert composed["trial"] == {"seed": 100_000, "runs": 2, "candidates": ["a", "b"], "margin": 0.0}
    with pytest.raises(EvaluationError, match="overlap the trial's 100000..100001"):
        compose({**evaluation, "seed": 99_999}, TRIAL, choose(TRIAL, ["a", "b"]), "trial")
    with pytest.raises(EvaluationError, match="rooms-1: the evaluation has no episodes of b"):
        compose({**evaluation, "per_scenario": {"a": evaluation["per_scenario"]["a"]}}, TRIAL,
                choose(TRIAL, ["a", "b"]), "trial")


def test_the_command_chooses_on_a_real_trial_and_scores_it_elsewhere(tmp_path, capsys):
    from server.cli import main

    scenarios = [parse_scenario(dict(CROSS, name=n, family="roads")) for n in ("x", "y")]
    slow = lambda world: (lambda *a: 0 * BaselinePolicy(world)(*a))  # noqa: E731  a rule that stands still
    factories = {"base": BaselinePolicy, "slow": slow}
    (tmp_path / "trial.json").write_text(json.dumps(evaluate(scenarios, factories, runs=2, seed=100_000)))
    (tmp_path / "eval.json").write_text(json.dumps(evaluate(scenarios, factories, runs=2, seed=0)))
    assert main(["choose", str(tmp_path / "trial.json"), "--candidates", "slow,base", "--evaluation",
                 str(tmp_path / "eval.json"), "--json", str(tmp_path / "out.json")]) == 0
    out = json.loads((tmp_path / "out.json").read_text())
    assert out["choice"] == {"x": "base", "y": "base"}  # standing still delivers no one
    evaluation = json.loads((tmp_path / "eval.json").read_text())
    assert out["per_scenario"]["trial"] == evaluation["per_scenario"]["base"]
    assert "chosen: slow 0, base 2" in capsys.readouterr().out
    # The candidates' trials may come in separate files (same scenarios, runs and seed).
    both = json.loads((tmp_path / "trial.json").read_text())
    for name in ("base", "slow"):
        (tmp_path / f"{name}.json").write_text(json.dumps({**both, "per_scenario": {name: both["per_scenario"][name]}}))
    assert main(["choose", str(tmp_path / "slow.json"), str(tmp_path / "base.json"), "--candidates", "slow,base"]) == 0
    assert "chosen: slow 0, base 2" in capsys.readouterr().out
    (tmp_path / "other.json").write_text(json.dumps({**both, "seed": 5}))
    assert main(["choose", str(tmp_path / "trial.json"), str(tmp_path / "other.json"), "--candidates", "base"]) == 2
    assert "differ in their scenarios, runs or seed" in capsys.readouterr().err
    assert main(["choose", str(tmp_path / "trial.json"), "--candidates", "base", "--evaluation",
                 str(tmp_path / "trial.json")]) == 2
    assert "overlap" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("{}")
    assert main(["choose", str(tmp_path / "bad.json"), "--candidates", "base"]) == 2
    assert "bad.json: not a traffic-rules evaluate --json result (no scenarios" in capsys.readouterr().err
