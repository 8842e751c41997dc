"""Evaluation over scenario sets: the paper's Table I (R_0 and R_∞, mean ± std over scenarios × runs).

Policies are given as factories ``world -> policy`` so that each is bound once per map (the
learned policy computes its hidden states there).

Nothing is dropped without a word (DESIGN §9): every episode is kept in ``per_scenario``, and
each summary counts its episodes as scored, unscored (no eligible agent, R is NaN) or non-finite
(R_∞ = −inf) and names the scenarios of the last two (:attr:`EpisodeMetrics.status`). R means are
over the scored episodes; every other mean is over all episodes (those metrics are defined for
every episode), except ``time_ratio``, which needs a delivered agent (its ``n`` says how many).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Sequence

import numpy as np

from sim.episode import EpisodeConfig, rollout
from sim.maps import Scenario
from sim.metrics import NONFINITE, SCORED, UNSCORED, EpisodeMetrics
from sim.world import World

PolicyFactory = Callable[[World], Callable]
UNLABELLED = "unlabelled"  # the family of scenarios whose file has no ``family``


class EvaluationError(ValueError):
    """A scenario set that cannot be evaluated as given (the message says why)."""


def run_scenario(
    scenario: Scenario, factory: PolicyFactory, runs: int, seed: int = 0, config: EpisodeConfig = EpisodeConfig(),
    world: World | None = None,
):
    """``runs`` episodes of one scenario as one batch; run ``k`` uses seed ``seed + k``."""
    world = world or World.for_scenario(scenario)
    policy = factory(world)
    return rollout(world, scenario, policy, seeds=[seed + k for k in range(runs)], config=config)


def _stat(values: Sequence[float]) -> dict:
    """Mean, std and count ``n`` of the values that are not NaN (R callers pass scored episodes only)."""
    a = np.asarray([v for v in values if not math.isnan(v)], dtype=np.float64)
    return {"mean": float(a.mean()) if len(a) else math.nan, "std": float(a.std()) if len(a) else math.nan,
            "n": int(len(a))}


def _where(per_scenario: dict[str, list[EpisodeMetrics]], status: str) -> dict[str, int]:
    """Episodes of ``status`` per scenario, for the scenarios that have any."""
    counts = {name: sum(m.status == status for m in ms) for name, ms in per_scenario.items()}
    return {name: n for name, n in counts.items() if n}


def summarise(per_scenario: dict[str, list[EpisodeMetrics]]) -> dict:
    """Aggregate metrics of one policy over scenarios × runs.

    Returns:
        ``R0``, ``Rinf`` (over scored episodes), ``delivered``, ``delivered_per_1k``, ``stuck``,
        ``stuck_share``, ``time_ratio`` (each ``{"mean", "std", "n"}``), ``stuck_total``,
        ``scenarios_with_stuck``, ``collisions``, ``min_separation``, ``scenarios``,
        ``episodes`` = ``episodes_scored + episodes_unscored + episodes_nonfinite``, and
        ``unscored`` / ``nonfinite``: ``{scenario: episodes}`` where there are any.
    """
    flat = [m for ms in per_scenario.values() for m in ms]
    scored = [m for m in flat if m.status == SCORED]
    unscored, nonfinite = _where(per_scenario, UNSCORED), _where(per_scenario, NONFINITE)
    return {
        "R0": _stat([m.R0 for m in scored]),
        "Rinf": _stat([m.Rinf for m in scored]),
        "delivered": _stat([m.delivered for m in flat]),
        "delivered_per_1k": _stat([m.delivered_per_1k for m in flat]),
        "stuck": _stat([m.stuck for m in flat]),
        "stuck_share": _stat([m.stuck_share for m in flat]),
        "stuck_total": int(sum(m.stuck for m in flat)),
        # A scenario counts as congested when any of its runs ends with stuck agents.
        "scenarios_with_stuck": int(sum(any(m.stuck for m in ms) for ms in per_scenario.values())),
        "time_ratio": _stat([m.time_ratio for m in flat]),
        "collisions": int(sum(m.collisions for m in flat)),
        "min_separation": float(min((m.min_separation for m in flat), default=math.inf)),
        "scenarios": len(per_scenario),
        "episodes": len(flat),
        "episodes_scored": len(scored),
        "episodes_unscored": sum(unscored.values()),
        "episodes_nonfinite": sum(nonfinite.values()),
        "unscored": unscored,
        "nonfinite": nonfinite,
    }


def family_of(scenario: Scenario) -> str:
    return scenario.family or UNLABELLED


def family_order(families) -> list[str]:
    """Sorted, with the unlabelled group last."""
    return sorted(set(families), key=lambda f: (f == UNLABELLED, f))


def evaluate(
    scenarios: Sequence[Scenario],
    policies: dict[str, PolicyFactory],
    runs: int = 10,
    seed: int = 0,
    progress: Callable[[str, str], None] | None = None,
) -> dict:
    """Every policy on every scenario, ``runs`` seeded episodes each.

    Raises:
        EvaluationError: two scenarios share a name (results are keyed by name; one would hide the other).

    Returns:
        ``{"policies": {name: summary}, "families": {family: {name: summary}}, "scenarios": [...],
        "scenario_families": {scenario: family}, "runs", "seed", "per_scenario": {name: {scenario:
        [episode metrics]}}}``; a summary is :func:`summarise`'s (``wall_s`` added overall).
    """
    twice = [n for n, c in Counter(s.name for s in scenarios).items() if c > 1]
    if twice:
        raise EvaluationError(f"scenario names must be unique, repeated: {', '.join(sorted(twice))}")
    out: dict = {"policies": {}, "families": {}, "scenarios": [s.name for s in scenarios],
                 "scenario_families": {s.name: family_of(s) for s in scenarios}, "runs": runs, "seed": seed,
                 "per_scenario": {}}
    per: dict[str, dict[str, list[EpisodeMetrics]]] = {name: {} for name in policies}
    wall = dict.fromkeys(policies, 0.0)
    for scenario in scenarios:
        world = World.for_scenario(scenario)  # built once, shared by every policy
        for name, factory in policies.items():
            if progress:
                progress(name, scenario.name)
            start = time.perf_counter()
            per[name][scenario.name] = run_scenario(scenario, factory, runs, seed, world=world).metrics
            wall[name] += time.perf_counter() - start
    for name in policies:
        summary = summarise(per[name])
        summary["wall_s"] = wall[name]
        out["policies"][name] = summary
        out["per_scenario"][name] = {k: [m.as_dict() for m in v] for k, v in per[name].items()}
    out["families"] = by_family(per, out["scenario_families"])
    return out


def by_family(per: dict[str, dict[str, list[EpisodeMetrics]]], families: dict[str, str]) -> dict:
    """``{family: {policy: summary}}`` of ``per = {policy: {scenario: episodes}}``, families in
    :func:`family_order`."""
    out = {}
    for family in family_order(families.values()):
        names = [s for s, f in families.items() if f == family]
        out[family] = {p: summarise({s: episodes[s] for s in names}) for p, episodes in per.items()}
    return out


def table(summaries: dict[str, dict]) -> str:
    """Markdown table in the shape of the paper's Table I, plus throughput and congestion columns.

    Args:
        summaries: ``{policy: summary}`` (:func:`summarise`), one row each.
    """
    n = max((s["scenarios"] for s in summaries.values()), default=0)
    lines = [
        f"| policy | R_0 | R_∞ | delivered / 1k steps | stuck share | scenarios with stuck (of {n}) | collisions "
        "| scored episodes |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, s in summaries.items():
        lines.append(
            f"| {name} | {_pm(s['R0'], 3)} | {_pm(s['Rinf'], 3)} | {_pm(s['delivered_per_1k'], 1)} "
            f"| {_pm(s['stuck_share'], 3)} | {s['scenarios_with_stuck']} | {s['collisions']} "
            f"| {s['episodes_scored']} of {s['episodes']} |"
        )
    return "\n".join(lines + notes(summaries))


def _pm(stat: dict, digits: int) -> str:
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def notes(summaries: dict[str, dict]) -> list[str]:
    """One line per kind of episode left out of the R means, saying how many and where.

    ``unscored (no eligible agent): il 10 of 300 episodes (test-015 ×10)``, one entry per policy,
    or ``each policy ...`` where they all agree; nothing when every episode was scored.
    """
    lines = []
    for key, label in (("unscored", "unscored (no eligible agent)"),
                       ("nonfinite", "R_∞ = −inf (an agent ended where SD is infinite)")):
        parts = {name: f"{s['episodes_' + key]} of {s['episodes']} episodes ("
                       + ", ".join(f"{scenario} ×{k}" for scenario, k in s[key].items()) + ")"
                 for name, s in summaries.items() if s[key]}
        if not parts:
            continue
        if len(parts) == len(summaries) > 1 and len(set(parts.values())) == 1:
            text = f"each policy {next(iter(parts.values()))}"
        else:
            text = ", ".join(f"{name} {part}" for name, part in parts.items())
        lines.append(f"{label}, left out of R_0 / R_∞: {text}")
    return lines


def report(results: dict, by: str | None = None) -> str:
    """The printed result: the overall table, after one table per family when ``by == "family"``."""
    if by is None:
        return table(results["policies"])
    blocks = []
    for family, summaries in results["families"].items():
        n = next(iter(summaries.values()))["scenarios"] if summaries else 0
        blocks.append(f"family {family} ({n} scenario{'s' * (n != 1)}):\n{table(summaries)}")
    n = len(results["scenarios"])
    blocks.append(f"all families ({n} scenario{'s' * (n != 1)}):\n{table(results['policies'])}")
    return "\n\n".join(blocks)
