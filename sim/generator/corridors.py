"""Family ``corridors``: the corridor network of a building, with T- and X-junctions, dead ends and rooms.

Corridors follow a coarse lattice of lines (spacings of 2 to 5 cells, the offices between
them filled). A random spanning tree over the lattice nodes (Kruskal on shuffled edges) makes
a building's corridors: T-junctions, crossings, corners and many dead ends; a few more edges
close loops, as fire-escape routes do; some lattice nodes are left out, so corridors are
irregular. One line may be a main corridor two cells wide. Some dead ends open into a small
room (2×2 cells). Sites: dead ends and rooms, where people leave and enter the corridors, and
a few exits where a corridor meets the building's outer wall.
"""

from __future__ import annotations

import numpy as np

from sim.generator.grid import connected, degree, make_layout
from sim.generator.layout import Layout

SPACING = (2, 5)  # cells between two corridor lines (1 on small maps, so that they have junctions too)
DROP_PROB = 0.15  # lattice nodes left out
LOOP_PROB = (0.1, 0.35)  # range of the per-map chance that a non-tree edge is kept
MAIN_PROB = 0.5  # chance of a two-cell-wide main corridor
ROOM_PROB = 0.4  # chance that a dead end opens into a room
MAX_EXITS = 3  # doors in the outer wall, where a corridor meets it


def layout(rng: np.random.Generator, width: int, height: int) -> Layout | None:
    """Draw a corridor network on a ``width × height`` map (blocks, even); None when it does not fit.

    Shapes:
        -> Layout.cells [width/2, height/2]
    """
    cw, ch = width // 2, height // 2
    xs, ys = _lines(rng, cw), _lines(rng, ch)
    if len(xs) < 2 or len(ys) < 2:
        return None
    nodes = [(i, j) for i in range(len(xs)) for j in range(len(ys)) if rng.random() >= DROP_PROB]
    present = set(nodes)
    edges = [(a, b) for a in nodes for b in ((a[0] + 1, a[1]), (a[0], a[1] + 1)) if b in present]
    tree, rest = _spanning_tree(rng, nodes, edges)
    if len(tree) != len(nodes) - 1:
        return None  # dropped nodes cut the lattice apart
    keep = float(rng.uniform(*LOOP_PROB))
    chosen = tree + [e for e in rest if rng.random() < keep]
    free = np.zeros((cw, ch), dtype=bool)  # [x, y] while drawing
    for (i, j), (k, l) in chosen:
        free[min(xs[i], xs[k]):max(xs[i], xs[k]) + 1, min(ys[j], ys[l]):max(ys[j], ys[l]) + 1] = True
    if rng.random() < MAIN_PROB:
        _widen(rng, free, xs, ys)
    sites = _rooms_and_ends(rng, free)
    if not connected(free) or len(sites) < 4 or not (degree(free.T)[free.T] >= 3).any():
        return None  # a corridor network has junctions; a lone bent corridor is not one
    return make_layout(free.T, sites)


def _lines(rng: np.random.Generator, n: int) -> list[int]:
    """Cell positions of corridor lines across an axis of n cells; spacings grow with n."""
    lo = 1 if n < 12 else SPACING[0]
    hi = int(np.clip(n // 5, lo, SPACING[1]))
    pos = int(rng.integers(0, 2))
    lines = []
    while pos < n:
        lines.append(pos)
        pos += 1 + int(rng.integers(lo, hi + 1))
    return lines


def _spanning_tree(rng: np.random.Generator, nodes: list, edges: list) -> tuple[list, list]:
    """Kruskal on shuffled edges: the tree's edges and the others, both in drawn order."""
    parent = {v: v for v in nodes}

    def root(v):
        while parent[v] != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    tree, rest = [], []
    for k in rng.permutation(len(edges)):
        a, b = edges[k]
        ra, rb = root(a), root(b)
        if ra == rb:
            rest.append(edges[k])
        else:
            parent[ra] = rb
            tree.append(edges[k])
    return tree, rest


def _widen(rng: np.random.Generator, free: np.ndarray, xs: list[int], ys: list[int]) -> None:
    """Double one corridor line, in place: its free cells get a free neighbour line beside them."""
    axis = int(rng.integers(2))
    lines = xs if axis == 0 else ys
    view = free if axis == 0 else free.T
    k = int(rng.integers(len(lines)))
    line = lines[k]
    # Beside the line, but not next to another one: that would merge two corridors into a hall.
    others = set(lines) - {line}
    options = [b for b in (line + 1, line - 1) if 0 <= b < view.shape[0] and not {b - 1, b, b + 1} & others]
    if options:
        view[options[0], :] |= view[line, :]


def _rooms_and_ends(rng: np.random.Generator, free: np.ndarray) -> dict[tuple[int, int], str]:
    """Open some dead ends into 2×2-cell rooms (in place); sites at rooms, dead ends and exits."""
    w, h = free.shape
    sites: dict[tuple[int, int], str] = {}
    deg = degree(free.T).T  # [x, y]
    for x, y in zip(*np.nonzero(free & (deg == 1))):
        x, y = int(x), int(y)
        room = _room_at(free, x, y) if rng.random() < ROOM_PROB else None
        if room is None:
            sites[(x, y)] = "dead_end"
            continue
        (a0, b0), (a1, b1) = room
        free[a0:a1, b0:b1] = True
        for a in range(a0, a1):
            for b in range(b0, b1):
                sites[(a, b)] = "room"
    edge = [(int(x), int(y)) for x, y in zip(*np.nonzero(free))
            if (x in (0, w - 1) or y in (0, h - 1)) and (int(x), int(y)) not in sites]
    for k in rng.permutation(len(edge))[:MAX_EXITS]:
        sites[edge[k]] = "exit"
    return sites


def _room_at(free: np.ndarray, x: int, y: int) -> tuple | None:
    """A 2×2-cell room beyond the dead end (x, y), clear of every other corridor, or None."""
    w, h = free.shape
    for dx, dy in ((1, 0), (0, 1), (-1, 0), (0, -1)):
        bx, by = x - dx, y - dy  # the corridor runs back this way
        if not (0 <= bx < w and 0 <= by < h and free[bx, by]):
            continue
        # The room's cells: two further along the corridor's direction, two across (centred as far as fits).
        ax = (x + dx, x + 2 * dx + 1) if dx > 0 else (x + 2 * dx, x + dx + 1) if dx < 0 else (x, x + 2)
        ay = (y + dy, y + 2 * dy + 1) if dy > 0 else (y + 2 * dy, y + dy + 1) if dy < 0 else (y, y + 2)
        (a0, a1), (b0, b1) = ax, ay
        if a0 < 0 or b0 < 0 or a1 > w or b1 > h:
            return None
        # A margin of one filled cell all round, but for the dead end it opens from (which
        # is always in the margin: the room starts one cell beyond it).
        m0, n0 = max(a0 - 1, 0), max(b0 - 1, 0)
        around = free[m0:a1 + 1, n0:b1 + 1].copy()
        around[x - m0, y - n0] = False
        return None if around.any() else ((a0, b0), (a1, b1))
    return None
