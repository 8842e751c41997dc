"""Flows between end cells: opposing pairs, crossings and bottleneck squeezes (v1 and v2 alike).

The caller picks the end cells (v1: periphery and dead ends; v2: a family's sites), the
candidate pairs and their weights; :func:`place_flows` then places ``n`` groups one flow at a
time. The first flow is an opposing pair (A->B, B->A), through a bottleneck when the map has
one; later flows cross an earlier route straight through one of its cells, or touch one, some
again as opposing pairs. Grids are ``[y, x]`` bool arrays, points ``(x, y)`` tuples.
"""

from __future__ import annotations

import numpy as np

from sim.generator.grid import STEPS, Hops


def place_flows(rng: np.random.Generator, free: np.ndarray, pairs: list[tuple], weight: np.ndarray,
                dist: dict, corridor: set, n: int, min_route: int, pair_prob: float,
                samples: int = 200) -> list[dict] | None:
    """Place ``n`` groups on candidate cell pairs, a flow at a time.

    Args:
        rng: the only source of randomness.
        free: free cells.
        pairs: candidate (start cell, goal cell) pairs.
        weight: sampling probability of each pair (sums to 1).
        dist: cell -> hop distances from it (``grid.Hops``), for every goal cell of ``pairs``.
        corridor: bottleneck cells; the first flow goes through one when there are any.
        n: number of groups.
        min_route: least block route (4-connected hops) from a start to its goal.
        pair_prob: chance that a later flow comes as an opposing pair.
        samples: pairs drawn per wanted kind of flow before falling back to the next kind.
    Returns:
        groups ``{"start": [x, y], "goal": [x, y]}`` at block centres, or None when the map
        cannot hold ``n`` groups.

    Shapes:
        free: [h, w] bool (cells); weight: [len(pairs)]
    """
    blocks = Hops(np.kron(free, np.ones((2, 2), dtype=bool)))
    block_dist: dict = {}
    routes: dict = {}  # pairs come up again and again; a route depends on the pair alone
    fields: dict = {}  # goal cell -> its hop field as nested lists, which a walk indexes fast

    def route_of(p: tuple, q: tuple) -> dict:
        if (p, q) not in routes:
            if q not in fields:
                fields[q] = dist[q].tolist()
            routes[p, q] = _route(fields[q], p)
        return routes[p, q]

    groups: list[dict] = []
    used: set = set()
    axes: dict = {}
    while len(groups) < n:
        two = n - len(groups) >= 2 and (not groups or rng.random() < pair_prob)
        wanted = ["corridor"] if corridor and (not groups or rng.random() < 0.3) else []
        wanted += ["cross", "touch", "any"] if groups else ["any"]
        placed = None
        for kind in wanted:
            for k in rng.choice(len(pairs), size=min(len(pairs), samples), p=weight):
                p, q = pairs[k]
                if kind == "any" or _flow_kind_ok(kind, route_of(p, q), corridor, axes):
                    placed = _assign_blocks(rng, p, q, two, used, blocks, block_dist, min_route)
                    if placed is not None:
                        break
            if placed is not None:
                break
        if placed is None:
            return None
        for cell, cell_axes in route_of(p, q).items():
            axes.setdefault(cell, set()).update(cell_axes)
        for s, g in placed:
            used.update((s, g))
            groups.append({"start": [s[0] + 0.5, s[1] + 0.5], "goal": [g[0] + 0.5, g[1] + 0.5]})
    return groups


def _route(dist_to_goal: list[list[int]], start: tuple[int, int]) -> dict:
    """Shortest cell route from start down the goal's BFS field (``[y][x]``), ties broken E, N, W, S.

    Returns:
        dict from each cell (x, y) of the route, in order, to the axes ('x', 'y') of the
        moves into and out of it.
    """
    h, w = len(dist_to_goal), len(dist_to_goal[0])
    x, y = start
    route: dict = {start: set()}
    while dist_to_goal[y][x] > 0:
        for dx, dy in STEPS:
            nx, ny = x + dx, y + dy
            if 0 <= nx < w and 0 <= ny < h and dist_to_goal[ny][nx] == dist_to_goal[y][x] - 1:
                route[(x, y)].add("x" if dy == 0 else "y")
                x, y = nx, ny
                route[(x, y)] = {"x" if dy == 0 else "y"}
                break
    return route


def _flow_kind_ok(kind: str, route: dict, corridor: set, axes: dict) -> bool:
    """Whether a route makes the wanted kind of flow ("corridor", "cross", "touch") against the routes so far."""
    if kind == "corridor":
        return any(c in corridor for c in route)
    if kind == "cross":
        # Straight through a cell that an earlier route passes along the other axis.
        return any(c in axes and a and not (a & axes[c]) for c, a in route.items())
    return any(c in axes for c in route)  # "touch"


def _assign_blocks(rng: np.random.Generator, p: tuple, q: tuple, two: bool, used: set,
                   blocks: Hops, block_dist: dict, min_route: int) -> list[tuple] | None:
    """Blocks for p->q (and q->p when ``two``): unused, and at least min_route apart."""
    def cell_blocks(cell: tuple, taken: set) -> list[tuple[int, int]]:
        options = [(2 * cell[0] + dx, 2 * cell[1] + dy) for dy in (0, 1) for dx in (0, 1)]
        return [options[i] for i in rng.permutation(4) if options[i] not in taken]

    def far(s: tuple, g: tuple) -> bool:
        if s not in block_dist:
            block_dist[s] = blocks([s])[0]
        return block_dist[s][g[1], g[0]] >= min_route

    chosen: list[tuple] = []
    taken = set(used)
    for a, b in ((p, q), (q, p))[: 2 if two else 1]:
        pick = next(((s, g) for s in cell_blocks(a, taken) for g in cell_blocks(b, taken)
                     if s != g and far(s, g)), None)
        if pick is None:
            return None
        chosen.append(pick)
        taken.update(pick)
    return chosen
