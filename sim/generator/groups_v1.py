"""Group placement of the road-map generator (``sim.generator.roads_v1``): ends at the periphery and dead ends.

Groups go at block centres of end cells, so that their routes oppose, cross, or squeeze
through the bottleneck (:func:`sim.generator.flows.place_flows`, shared with v2). Grids here
are bool ``[y, x]`` arrays (the generator's cell layouts), points ``(x, y)`` tuples.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sim.generator.flows import place_flows
from sim.generator.grid import Hops, degree

if TYPE_CHECKING:
    from sim.generator.roads_v1 import GeneratorConfig


def place_groups(rng: np.random.Generator, free: np.ndarray, corridor: set,
                 config: GeneratorConfig) -> list[dict] | None:
    """Pick group starts and goals that force opposing, crossing and bottleneck flows.

    Ends are dead ends and cells on the map's edge (every cell when fewer than four); pairs
    of ends at least ``min_route // 2`` cells apart are drawn with weight ``distance²``.
    Returns None when the map cannot hold the drawn number of groups.
    """
    ch, cw = free.shape
    deg = degree(free)
    cells = [(int(x), int(y)) for y, x in zip(*np.nonzero(free))]
    ends = [(x, y) for x, y in cells
            if deg[y, x] == 1 or x in (0, cw - 1) or y in (0, ch - 1)]
    if len(ends) < 4:
        ends = cells
    dist = dict(zip(ends, Hops(free)(ends)))
    # Cells k apart hold blocks up to 2k + 1 apart; the block check in place_flows is exact.
    pairs = [(p, q) for p in ends for q in ends if dist[q][p[1], p[0]] >= config.min_route // 2]
    if not pairs:
        return None
    weight = np.array([float(dist[q][p[1], p[0]]) ** 2 for p, q in pairs])
    weight /= weight.sum()
    n = int(rng.integers(config.min_groups, config.max_groups + 1))
    return place_flows(rng, free, pairs, weight, dist, corridor, n, config.min_route, config.pair_prob)
