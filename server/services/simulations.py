"""Server-side simulation of a stored scenario with the shared ``rollout`` (DESIGN §7), and the
site trial (:func:`run_trial`, :mod:`sim.trial`): which candidate rule the map should get.

:func:`check_budget` runs in the request; :func:`run_simulation` and :func:`run_trial` are
CPU-bound and run in the
service's worker pool, never on the event loop. Each run builds its own world, so concurrent
simulations share nothing mutable with the velocity queries.
"""

from __future__ import annotations

import math
import time

import numpy as np

from model import PolicyError, policy_for
from model.policies import BUILTIN
from server.errors import Invalid, TooLarge
from server.services.models import ModelRegistry
from server.settings import Settings
from sim.episode import EpisodeConfig, rollout
from sim.maps import Scenario
from sim.metrics import SCORED
from sim.trial import choose
from sim.world import World


def check_budget(spec, runs: int, steps: int | None, settings: Settings) -> int:
    """The horizon to simulate, after checking the request against the limits.

    Raises:
        Invalid: the map has no groups (nothing to simulate).
        TooLarge: more runs or steps, or more agent slots × steps, than the settings allow.
    """
    if not isinstance(spec, Scenario):
        raise Invalid([("map", "a map without groups cannot be simulated; upload a scenario")])
    horizon = steps or spec.horizon
    if runs > settings.max_simulation_runs:
        raise TooLarge([("runs", f"at most {settings.max_simulation_runs} runs per request, got {runs}")])
    if horizon > settings.max_simulation_steps:
        raise TooLarge([("steps", f"at most {settings.max_simulation_steps} steps per simulation, got {horizon}")])
    cost = runs * spec.max_agents * horizon
    if cost > settings.max_simulation_agent_steps:
        raise TooLarge([("steps", f"runs × max_agents × steps = {runs} × {spec.max_agents} × {horizon} = {cost} "
                                  f"exceeds the limit {settings.max_simulation_agent_steps}")])
    return horizon


def _policy(name: str, world: World, models: ModelRegistry):
    """``baseline``, ``expert`` or a registered model id (never a path) bound to ``world``; else 422."""
    try:
        return policy_for(name, world, models.lookup)
    except PolicyError as err:
        raise Invalid([("policy", str(err))]) from None


def _finite(value):
    """JSON has no NaN or infinity: an undefined metric (no arrivals) becomes null."""
    value = value.item() if hasattr(value, "item") else value
    return None if isinstance(value, float) and not math.isfinite(value) else value


def run_simulation(spec: Scenario, policy: str, runs: int, seed: int, horizon: int, models: ModelRegistry) -> dict:
    """Roll out ``runs`` seeded environments and return metrics and the recorded trajectory.

    Returns:
        ``{"policy", "steps", "seeds", "metrics", "trajectory": {"positions", "alive", "group"},
        "counts": {"alive", "delivered", "stuck"}, "wall_s"}``, counts per step and run ([steps + 1][runs]),
        with positions rounded to 1e-4 blocks (a playback does not need more, and JSON stays small).
    """
    spec = spec.model_copy(update={"horizon": horizon})
    world = World.for_scenario(spec)
    seeds = [seed + k for k in range(runs)]
    start = time.perf_counter()
    result = rollout(world, spec, _policy(policy, world, models), seeds=seeds, config=EpisodeConfig(record=True))
    wall = time.perf_counter() - start
    t = result.trajectory
    return {
        "policy": policy, "steps": horizon, "seeds": seeds, "wall_s": wall,
        "metrics": [{k: _finite(v) for k, v in m.as_dict().items()} for m in result.metrics],
        "trajectory": {"positions": np.round(t.positions.astype(np.float64), 4).tolist(),
                       "alive": t.alive.astype(bool).tolist(), "group": t.group.astype(int).tolist()},
        "counts": {"alive": t.alive.sum(-1).astype(int).tolist(), "delivered": t.delivered.astype(int).tolist(),
                   "stuck": t.stuck.astype(int).tolist()},
    }


def check_trial(spec, candidates: list[str], runs: int, steps: int | None, settings: Settings,
                models: ModelRegistry) -> int:
    """The horizon of a trial, after the simulation limits (for the trial's runs of one candidate
    and for all candidates together) and the names (each known, none twice).

    Raises:
        Invalid: no groups, a candidate repeated or unknown. TooLarge: past a limit.
    """
    horizon = check_budget(spec, runs, steps, settings)
    cost = len(candidates) * runs * spec.max_agents * horizon
    if cost > settings.max_simulation_agent_steps:
        raise TooLarge([("candidates", f"candidates × runs × max_agents × steps = {len(candidates)} × {runs} × "
                                       f"{spec.max_agents} × {horizon} = {cost} exceeds the limit "
                                       f"{settings.max_simulation_agent_steps}")])
    twice = sorted({c for c in candidates if candidates.count(c) > 1})
    if twice:
        raise Invalid([("candidates", f"each candidate once; repeated: {', '.join(twice)}")])
    for name in candidates:  # resolved by name only, before anything is simulated
        if name not in BUILTIN and models.lookup(name) is None:
            raise Invalid([("candidates", f"unknown policy {name!r}: 'baseline', 'expert' or a registered model id")])
    return horizon


def run_trial(spec: Scenario, candidates: list[str], runs: int, seed: int, horizon: int, margin: float,
              models: ModelRegistry) -> dict:
    """Roll every candidate out on the map with the same ``runs`` trial seeds and choose one.

    Returns:
        ``{"chosen", "scores": [{"policy", "Rinf", "R0", "delivered_per_1k", "scored"}], "seeds",
        "steps", "margin"}`` (means over the scored episodes; None where none is scored).
    """
    spec = spec.model_copy(update={"horizon": horizon})
    world = World.for_scenario(spec)
    seeds = [seed + k for k in range(runs)]
    episodes = {name: rollout(world, spec, _policy(name, world, models), seeds=seeds).metrics for name in candidates}
    trial = {"scenarios": [spec.name], "per_scenario": {n: {spec.name: [m.as_dict() for m in ms]}
                                                        for n, ms in episodes.items()}}
    chosen = choose(trial, candidates, margin)[spec.name]["chosen"]
    def mean(xs):
        return _finite(float(np.mean(xs))) if xs else None

    scores = []
    for name, ms in episodes.items():
        scored = [m for m in ms if m.status == SCORED]
        scores.append({"policy": name, "Rinf": mean([m.Rinf for m in scored]), "R0": mean([m.R0 for m in scored]),
                       "delivered_per_1k": float(np.mean([m.delivered_per_1k for m in ms])), "scored": len(scored)})
    return {"chosen": chosen, "scores": scores, "seeds": seeds, "steps": horizon, "margin": margin}
