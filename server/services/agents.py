"""Per-agent status of a velocity query: which agents the rule may answer, and why not the others.

Statuses, in the order they are tested (the first that holds wins):

- ``off_map``: the position lies outside the map rectangle ``[0, W] × [0, H]``;
- ``in_obstacle``: the position is not in free configuration space (inside an obstacle inflated
  by the agent radius, or closer than the radius to the wall; ``VisibilityGraph.is_free``);
- ``unreachable`` (goal agents only): the goal is outside the map or not free;
- ``at_goal`` (goal agents only): the agent stands in its goal's block, the episode's arrival
  rule (``BlockGrid.locate``): an episode deletes such an agent, so it is told to stop;
- ``unreachable``: no collision-free path, ``SD(x, g) = inf`` (found by the SP query itself);
- ``ok``: the rule answers.

Every status but ``ok`` gets velocity ``[0, 0]``.
"""

from __future__ import annotations

import numpy as np

from sim.world import World

STATUSES = ("ok", "at_goal", "off_map", "in_obstacle", "unreachable")
OK, AT_GOAL, OFF_MAP, IN_OBSTACLE, UNREACHABLE = range(len(STATUSES))


def _on_map(world: World, points: np.ndarray) -> np.ndarray:
    w, h = world.spec.width, world.spec.height
    return (points[:, 0] >= 0) & (points[:, 0] <= w) & (points[:, 1] >= 0) & (points[:, 1] <= h)


def position_status(world: World, positions: np.ndarray, goals: np.ndarray, has_goal: np.ndarray) -> np.ndarray:
    """Status codes that need no path query: everything but the ``SD = inf`` case.

    Args:
        positions, goals: [N, 2] float64 (goal rows of tentative-velocity agents are ignored).
        has_goal: [N] bool.

    Returns:
        [N] int64 codes, indices into :data:`STATUSES`.
    """
    status = np.full(len(positions), OK, dtype=np.int64)
    on_map = _on_map(world, positions)
    status[~on_map] = OFF_MAP
    rest = np.flatnonzero(on_map)
    status[rest[~world.graph.is_free(positions[rest])]] = IN_OBSTACLE
    asks = np.flatnonzero((status == OK) & has_goal)
    if len(asks):
        g = goals[asks]
        good = _on_map(world, g)
        good[good] = world.graph.is_free(g[good])
        status[asks[~good]] = UNREACHABLE
        here = world.grid.locate(positions[asks])[0]
        there = world.grid.locate(g)[0]
        status[asks[good & (here == there) & (here >= 0)]] = AT_GOAL
    return status


def names(status: np.ndarray) -> list[str]:
    """Codes to their names. Shapes: [N] -> N strings."""
    return [STATUSES[s] for s in status.tolist()]
