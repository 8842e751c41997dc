"""Group placement of the road-map generator (``sim.generator.roads_v1``), and hop distances on a grid.

Groups go at block centres at the periphery or at dead ends, so that their routes oppose,
cross, or squeeze through the bottleneck. Grids here are bool ``[y, x]`` arrays (the
generator's cell and block layouts), points ``(x, y)`` tuples.
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

import numpy as np

from sim.blocks import DIRECTIONS, neighbour_free

if TYPE_CHECKING:
    from sim.generator.roads_v1 import GeneratorConfig

# The block network's neighbour order E, N, W, S as (dx, dy); fixed so that routes are reproducible.
_STEPS = tuple((int(dx), int(dy)) for dx, dy in DIRECTIONS)


def hop_distances(free: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """Hop distances on a bool grid from ``source`` = (x, y); -1 where unreachable."""
    h, w = free.shape
    dist = np.full((h, w), -1, dtype=np.int64)
    dist[source[1], source[0]] = 0
    queue = deque([source])
    while queue:
        x, y = queue.popleft()
        for dx, dy in _STEPS:
            nx, ny = x + dx, y + dy
            if 0 <= nx < w and 0 <= ny < h and free[ny, nx] and dist[ny, nx] < 0:
                dist[ny, nx] = dist[y, x] + 1
                queue.append((nx, ny))
    return dist


def place_groups(rng: np.random.Generator, free: np.ndarray, corridor: set,
                 config: GeneratorConfig) -> list[dict] | None:
    """Pick group starts and goals that force opposing, crossing and bottleneck flows.

    The first flow is an opposing pair (A->B, B->A), through the bottleneck when the map has
    one; later flows cross existing routes at a junction, some again as opposing pairs.
    Returns None when the map cannot hold the drawn number of groups.
    """
    ch, cw = free.shape
    deg = neighbour_free(free.T).sum(0).T  # free neighbours of each cell, [y, x]
    cells = [(int(x), int(y)) for y, x in zip(*np.nonzero(free))]
    ends = [(x, y) for x, y in cells
            if deg[y, x] == 1 or x in (0, cw - 1) or y in (0, ch - 1)]
    if len(ends) < 4:
        ends = cells
    dist = {c: hop_distances(free, c) for c in ends}
    # Cells k apart hold blocks up to 2k + 1 apart; the block check below is exact.
    pairs = [(p, q) for p in ends for q in ends if dist[q][p[1], p[0]] >= config.min_route // 2]
    if not pairs:
        return None
    weight = np.array([float(dist[q][p[1], p[0]]) ** 2 for p, q in pairs])
    weight /= weight.sum()
    blocks = np.kron(free, np.ones((2, 2), dtype=bool))
    block_dist: dict = {}
    n = int(rng.integers(config.min_groups, config.max_groups + 1))
    groups: list[dict] = []
    used: set = set()
    axes: dict = {}
    while len(groups) < n:
        two = n - len(groups) >= 2 and (not groups or rng.random() < config.pair_prob)
        wanted = ["corridor"] if corridor and (not groups or rng.random() < 0.3) else []
        wanted += ["cross", "touch", "any"] if groups else ["any"]
        placed = None
        for kind in wanted:
            for k in rng.choice(len(pairs), size=min(len(pairs), 200), p=weight):
                p, q = pairs[k]
                route = _route(dist[q], p)
                if _flow_kind_ok(kind, route, corridor, axes):
                    placed = _assign_blocks(rng, p, q, two, used, blocks, block_dist, config)
                    if placed is not None:
                        break
            if placed is not None:
                break
        if placed is None:
            return None
        for cell, cell_axes in route.items():
            axes.setdefault(cell, set()).update(cell_axes)
        for s, g in placed:
            used.update((s, g))
            groups.append({"start": [s[0] + 0.5, s[1] + 0.5], "goal": [g[0] + 0.5, g[1] + 0.5]})
    return groups


def _route(dist_to_goal: np.ndarray, start: tuple[int, int]) -> dict:
    """Shortest cell route from start down the goal's BFS field, ties broken E, N, W, S.

    Returns:
        dict from each cell (x, y) of the route, in order, to the axes ('x', 'y') of the
        moves into and out of it.
    """
    h, w = dist_to_goal.shape
    x, y = start
    route: dict = {start: set()}
    while dist_to_goal[y, x] > 0:
        for dx, dy in _STEPS:
            nx, ny = x + dx, y + dy
            if 0 <= nx < w and 0 <= ny < h and dist_to_goal[ny, nx] == dist_to_goal[y, x] - 1:
                route[(x, y)].add("x" if dy == 0 else "y")
                x, y = nx, ny
                route[(x, y)] = {"x" if dy == 0 else "y"}
                break
    return route


def _flow_kind_ok(kind: str, route: dict, corridor: set, axes: dict) -> bool:
    """Whether a route makes the wanted kind of flow against the routes placed so far."""
    if kind == "corridor":
        return any(c in corridor for c in route)
    if kind == "cross":
        # Straight through a cell that an earlier route passes along the other axis.
        return any(c in axes and a and not (a & axes[c]) for c, a in route.items())
    if kind == "touch":
        return any(c in axes for c in route)
    return True


def _assign_blocks(rng: np.random.Generator, p: tuple, q: tuple, two: bool, used: set,
                   blocks: np.ndarray, block_dist: dict,
                   config: GeneratorConfig) -> list[tuple] | None:
    """Blocks for p->q (and q->p when ``two``): unused, and at least min_route apart."""
    def cell_blocks(cell: tuple, taken: set) -> list[tuple[int, int]]:
        options = [(2 * cell[0] + dx, 2 * cell[1] + dy) for dy in (0, 1) for dx in (0, 1)]
        return [options[i] for i in rng.permutation(4) if options[i] not in taken]

    def far(s: tuple, g: tuple) -> bool:
        if s not in block_dist:
            block_dist[s] = hop_distances(blocks, s)
        return block_dist[s][g[1], g[0]] >= config.min_route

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
