"""A site trial: which of several rules a map gets, decided by simulating each of them there.

A rule trained on many kinds of maps is still worse than another on some maps (DESIGN §9,
do-no-harm). A site knows its own floor plan and demand (a scenario), so before it serves a rule
it can roll out each candidate on that scenario with *trial seeds* and keep the best: the answer
is about this map, not about a family's mean. :func:`choose` makes that decision from an
evaluation result (``traffic-rules evaluate --seed TRIAL_SEED --runs K``), and :func:`compose`
scores the decision honestly: on seeds the trial never saw, each scenario plays the episodes of
the rule chosen for it, so a composed result compares episode for episode with its candidates'.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from sim.evaluate import EvaluationError, by_family, summarise
from sim.metrics import EpisodeMetrics

TRIAL_SEED = 100_000  # trial seeds start here: far from evaluation (0, 20,000) and validation seeds


def _mean_rinf(episodes: Sequence[dict]) -> float:
    values = [e["Rinf"] for e in episodes if e["Rinf"] is not None and math.isfinite(e["Rinf"])]
    return sum(values) / len(values) if values else math.nan


def choose(trial: dict, candidates: Sequence[str], margin: float = 0.0) -> dict[str, dict]:
    """Per scenario of a trial evaluation, the candidate to serve.

    The best mean R_∞ over the candidate's scored trial episodes wins, where a later candidate
    must beat the pick so far by more than ``margin`` (a few trial seeds are noisy; the margin
    keeps the simpler rule unless another is clearly better); ties go to the earlier candidate,
    and so does a scenario where none is scored (list the simplest rule first).

    Returns:
        ``{scenario: {"chosen": name, "Rinf": {name: mean R_∞ (NaN where unscored)}, "margin"}}``.

    Raises:
        EvaluationError: no candidates, or one the trial did not evaluate.
    """
    if not candidates:
        raise EvaluationError("choose needs at least one candidate")
    if not (math.isfinite(margin) and margin >= 0):
        raise EvaluationError(f"margin must be a finite number ≥ 0, got {margin}")
    missing = [c for c in candidates if c not in trial["per_scenario"]]
    if missing:
        raise EvaluationError(f"the trial did not evaluate {', '.join(missing)}; it has "
                              f"{', '.join(trial['per_scenario'])}")
    out = {}
    for scenario in trial["scenarios"]:
        scores = {c: _mean_rinf(trial["per_scenario"][c][scenario]) for c in candidates}
        best = candidates[0]
        for c in candidates[1:]:
            if math.isfinite(scores[c]) and not scores[c] <= scores[best] + margin:  # NaN never wins, ties stay
                best = c
        out[scenario] = {"chosen": best, "Rinf": scores, "margin": margin}
    return out


def compose(evaluation: dict, trial: dict, choice: dict[str, dict], label: str) -> dict:
    """An evaluation result (the format of :func:`sim.evaluate.evaluate`) of the policy ``label``
    that plays, on every scenario, the episodes of the candidate ``choice`` chose there.

    Raises:
        EvaluationError: the evaluation's seeds overlap the trial's (the decision would have seen
            the episodes it is scored on), or a scenario has no choice or no episodes of its
            chosen candidate.
    """
    seen = set(range(trial["seed"], trial["seed"] + trial["runs"]))
    scored = set(range(evaluation["seed"], evaluation["seed"] + evaluation["runs"]))
    if seen & scored:
        raise EvaluationError(f"the evaluation's seeds {evaluation['seed']}..{evaluation['seed'] + evaluation['runs'] - 1} "
                              f"overlap the trial's {trial['seed']}..{trial['seed'] + trial['runs'] - 1}")
    per: dict[str, list[dict]] = {}
    for scenario in evaluation["scenarios"]:
        if scenario not in choice:
            raise EvaluationError(f"{scenario}: the trial made no choice there")
        chosen = choice[scenario]["chosen"]
        episodes = evaluation["per_scenario"].get(chosen, {}).get(scenario)
        if episodes is None:
            raise EvaluationError(f"{scenario}: the evaluation has no episodes of {chosen}, the trial's choice")
        per[scenario] = episodes
    metrics = {s: [EpisodeMetrics(**e) for e in eps] for s, eps in per.items()}
    families = evaluation["scenario_families"]
    return {"policies": {label: summarise(metrics)}, "families": by_family({label: metrics}, families),
            "scenarios": list(evaluation["scenarios"]), "scenario_families": families,
            "runs": evaluation["runs"], "seed": evaluation["seed"], "per_scenario": {label: per},
            "choice": {s: choice[s]["chosen"] for s in evaluation["scenarios"]},
            "trial": {"seed": trial["seed"], "runs": trial["runs"],
                      "candidates": list(next(iter(choice.values()))["Rinf"]),
                      "margin": next(iter(choice.values()))["margin"]}}
