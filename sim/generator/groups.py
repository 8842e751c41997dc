"""Groups of v2 scenarios: flows between a layout's sites, as many as the map's size calls for.

The family says where people start and end (its sites and their kinds); this module picks
pairs of sites far enough apart to be a trip and short enough for the horizon cap, prefers
pairs of different kinds (a bay and a station, a gate and a hub), finds the map's bottlenecks
(cut cells between sizeable parts) and hands them to the flow placement that v1 uses too
(:func:`sim.generator.flows.place_flows`): opposing pairs, crossings, squeezes.
"""

from __future__ import annotations

import numpy as np

from sim.generator.flows import place_flows
from sim.generator.grid import Hops, bottlenecks
from sim.generator.layout import Layout

# Sites beyond this many are subsampled: every site costs one BFS and pairs grow as its square.
MAX_SITES = 64
# Pairs drawn per wanted kind of flow (v1 draws 200): a route walk costs about 0.4 ms on a big map.
SAMPLES = 60
# A pair of sites of different kinds is this much likelier than a pair of one kind.
MIXED_KINDS = 2.0


def group_range(width: int, height: int, least: int = 2, most: int = 12) -> tuple[int, int]:
    """How many groups a map of this size gets: from (2, 4) at 12×12 to (4, 12) at 64×64, linear in the mean side.

    Returns:
        (lo, hi), inclusive.
    """
    side = (width + height) / 2
    hi = int(np.clip(round(4 + 8 * (side - 12) / 52), 4, most))
    return max(least, hi // 3), max(least, hi)


def min_route(width: int, height: int, least: int = 10) -> int:
    """Least block route of a group: v1's 10 on small maps, a quarter of the perimeter's half on large ones."""
    return max(least, (width + height) // 4)


def place_groups(rng: np.random.Generator, layout: Layout, n: int, least_route: int, most_route: float,
                 pair_prob: float) -> list[dict] | None:
    """Up to ``n`` groups between the layout's sites.

    Args:
        rng: the only source of randomness.
        layout: the family's drawing (connected cells).
        n: groups wanted; fewer when the sites cannot hold them (each group takes two of
            their blocks), at least 2.
        least_route: least block route (4-connected hops) of a group.
        most_route: longest cell route (hops) of a candidate pair, so that its SD stays
            within what the horizon cap allows; the exact SD check comes later.
        pair_prob: chance that a later flow comes as an opposing pair.
    Returns:
        groups (block centres), or None when the sites allow fewer than two.
    """
    free = layout.cells.T  # [y, x], as the shared grid helpers read it
    ends, kinds = [], {}
    for (a, b), kind in zip(layout.sites.tolist(), layout.kinds):
        if (a, b) not in kinds:
            ends.append((a, b))
            kinds[(a, b)] = kind
    if len(ends) > MAX_SITES:
        ends = [ends[i] for i in sorted(rng.choice(len(ends), size=MAX_SITES, replace=False))]
    if len(ends) < 2:
        return None
    fields = Hops(free)(ends)  # [S, h, w]
    xy = np.array(ends)
    hops = fields[:, xy[:, 1], xy[:, 0]].T  # [start, goal]: cells from end i to end j
    label = np.array([kinds[c] for c in ends])
    ok = (hops >= least_route // 2) & (hops <= most_route)
    n = min(n, 2 * len(ends))
    if not ok.any() or n < 2:
        return None
    i, j = np.nonzero(ok)
    pairs = [(ends[a], ends[b]) for a, b in zip(i.tolist(), j.tolist())]
    weight = hops[i, j].astype(np.float64) ** 2 * np.where(label[i] != label[j], MIXED_KINDS, 1.0)
    weight /= weight.sum()
    dist = dict(zip(ends, fields))
    return place_flows(rng, free, pairs, weight, dist, bottlenecks(free), n, least_route, pair_prob, SAMPLES)
