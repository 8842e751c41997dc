"""Evaluation over scenario sets: the paper's Table I (R_0 and R_∞, mean ± std over scenarios × runs).

Policies are given as factories ``world -> policy`` so that each is bound once per map (the
learned policy computes its hidden states there).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from sim.episode import EpisodeConfig, rollout
from sim.maps import Scenario
from sim.metrics import EpisodeMetrics
from sim.world import World

PolicyFactory = Callable[[World], Callable]


def run_scenario(
    scenario: Scenario, factory: PolicyFactory, runs: int, seed: int = 0, config: EpisodeConfig = EpisodeConfig(),
    world: World | None = None,
):
    """``runs`` episodes of one scenario as one batch; run ``k`` uses seed ``seed + k``."""
    world = world or World.for_scenario(scenario)
    policy = factory(world)
    return rollout(world, scenario, policy, seeds=[seed + k for k in range(runs)], config=config)


def _stat(values: Sequence[float]) -> dict:
    a = np.asarray([v for v in values if not math.isnan(v)], dtype=np.float64)
    return {"mean": float(a.mean()) if len(a) else math.nan, "std": float(a.std()) if len(a) else math.nan}


def summarise(per_scenario: dict[str, list[EpisodeMetrics]]) -> dict:
    """Aggregate metrics of one policy over scenarios × runs."""
    flat = [m for ms in per_scenario.values() for m in ms]
    return {
        "R0": _stat([m.R0 for m in flat]),
        "Rinf": _stat([m.Rinf for m in flat]),
        "delivered": _stat([m.delivered for m in flat]),
        "stuck": _stat([m.stuck for m in flat]),
        "stuck_total": int(sum(m.stuck for m in flat)),
        # A scenario counts as congested when any of its runs ends with stuck agents.
        "scenarios_with_stuck": int(sum(any(m.stuck for m in ms) for ms in per_scenario.values())),
        "time_ratio": _stat([m.time_ratio for m in flat]),
        "collisions": int(sum(m.collisions for m in flat)),
        "min_separation": float(min(m.min_separation for m in flat)),
        "episodes": len(flat),
    }


def evaluate(
    scenarios: Sequence[Scenario],
    policies: dict[str, PolicyFactory],
    runs: int = 10,
    seed: int = 0,
    progress: Callable[[str, str], None] | None = None,
) -> dict:
    """Every policy on every scenario, ``runs`` seeded episodes each.

    Returns:
        ``{"policies": {name: summary}, "scenarios": [...], "runs", "seed", "per_scenario": ...}``
    """
    out: dict = {"policies": {}, "scenarios": [s.name for s in scenarios], "runs": runs, "seed": seed,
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
    return out


def table(results: dict) -> str:
    """Markdown table in the shape of the paper's Table I, plus congestion columns."""
    n = len(results["scenarios"])
    lines = [
        f"| policy | R_0 | R_∞ | delivered / episode | stuck / episode | scenarios with stuck (of {n}) | collisions |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, s in results["policies"].items():
        lines.append(
            f"| {name} | {s['R0']['mean']:.3f} ± {s['R0']['std']:.3f} | {s['Rinf']['mean']:.3f} ± {s['Rinf']['std']:.3f} "
            f"| {s['delivered']['mean']:.1f} | {s['stuck']['mean']:.2f} | {s['scenarios_with_stuck']} | {s['collisions']} |"
        )
    return "\n".join(lines)
