"""The horizon that follows from the routes, so that every group has eligible agents (DESIGN §8, §9).

An agent counts in the metric's set when it is born at ``t0 ≤ T − 2·SD(x0, g)/v_max``. A group
whose longest trip needs ``2·SD/v_max`` steps of the horizon therefore needs ``T`` beyond that
by the time its agents take to be born: the *slack*, at least 100 steps and at least the time
the group's share of the crowd needs to leave its start (one agent per ``2r/v_max`` steps, the
spacing at which the next one fits). ``T`` is rounded up to a multiple of 50 and is never below
v1's 500, so small maps keep v1's horizon; a scenario that would need more than the cap is
refused, as is one with an unreachable goal.
"""

from __future__ import annotations

import math

import numpy as np

from sim.paths import VisibilityGraph


class Ineligible(ValueError):
    """Some group of a scenario could have no eligible agent within the horizon cap."""


def shortest_distances(width: int, height: int, obstacles: list, groups: list[dict], radius: float) -> np.ndarray:
    """Exact ``SD(start, goal)`` of each group (DESIGN §4), ``inf`` when unreachable.

    Shapes:
        obstacles: [R, 4]; groups: G dicts with "start", "goal" -> [G] float64
    """
    graph = VisibilityGraph.build(width, height, np.asarray(obstacles, dtype=np.float64).reshape(-1, 4), radius)
    starts = np.array([g["start"] for g in groups], dtype=np.float64)
    goals = np.array([g["goal"] for g in groups], dtype=np.float64)
    return graph.distance(starts, goals)


def horizon_for(sd: np.ndarray, max_agents: int, radius: float, v_max: float, *, least: int = 500,
                cap: int = 2000, slack: int = 100, step: int = 50) -> int:
    """``T = max(least, round_up(2·max SD / v_max + slack', step))``, ``slack' = max(slack, spawn time of a share)``.

    Args:
        sd: each group's ``SD(start, goal)``.
        max_agents: the crowd; a group's share is ``ceil(max_agents / G)``.
        radius, v_max: agent parameters.
        least, cap: bounds of the horizon (steps).
        slack: least steps between the last eligible birth of the longest trip and ``T − 2·SD/v_max``.
        step: rounding of ``T``.
    Returns:
        the horizon in steps.
    Raises:
        Ineligible: naming the group whose goal is unreachable or whose trip needs ``T > cap``.

    Shapes:
        sd: [G]
    """
    sd = np.asarray(sd, dtype=np.float64)
    if not np.isfinite(sd).all():
        k = int(np.flatnonzero(~np.isfinite(sd))[0])
        raise Ineligible(f"groups[{k}]: goal unreachable from its start (SD is infinite)")
    share = math.ceil(max_agents / len(sd))
    spawn = math.ceil(share * 2 * radius / v_max)
    longest = int(np.argmax(sd))
    need = 2 * float(sd[longest]) / v_max + max(slack, spawn)
    horizon = max(least, step * math.ceil(need / step - 1e-9))
    if horizon > cap:
        raise Ineligible(f"groups[{longest}]: SD {sd[longest]:.1f} needs a horizon of {horizon} steps "
                         f"(2·SD/v_max + {max(slack, spawn)} slack), over the cap of {cap}")
    return horizon
