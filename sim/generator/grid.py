"""Helpers on bool grids shared by every family: connectivity, loops, hop distances, bottlenecks, rectangles.

Grids here are indexed ``[y, x]`` (rows of constant y, as ``roads_v1`` draws its cells); points
are ``(x, y)`` tuples. A :class:`~sim.generator.layout.Layout`'s ``cells`` are ``[x, y]``, so the
v2 code hands ``layout.cells.T`` in.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from sim.blocks import DIRECTIONS, components, neighbour_free
from sim.generator.layout import Layout

# The block network's neighbour order E, N, W, S as (dx, dy); fixed so that routes are reproducible.
STEPS = tuple((int(dx), int(dy)) for dx, dy in DIRECTIONS)


def connected(free: np.ndarray) -> bool:
    """True when the free cells are non-empty and one 4-connected component. Shapes: free [h, w] bool."""
    return bool(free.any()) and int(components(free).max()) == 0


def loops(free: np.ndarray) -> int:
    """Independent cycles of the 4-neighbour graph of a connected grid (edges - nodes + 1)."""
    edges = (free[:, 1:] & free[:, :-1]).sum() + (free[1:, :] & free[:-1, :]).sum()
    return int(edges) - int(free.sum()) + 1


def hop_distances(free: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """Hop distances on a bool grid from ``source`` = (x, y); -1 where unreachable.

    Shapes:
        free: [h, w] bool -> [h, w] int64
    """
    return Hops(free)([source])[0]


class Hops:
    """Hop distances on one bool grid from many sources: the 4-neighbour graph built once.

    One breadth-first search per source in compiled code (``scipy.sparse.csgraph``); the
    distances are exact integers, so any BFS gives the same fields.

    Shapes:
        free: [h, w] bool; __call__: S (x, y) sources -> [S, h, w] int64, -1 where unreachable
    """

    def __init__(self, free: np.ndarray):
        self.shape = free.shape
        h, w = free.shape
        self.index = np.full(free.shape, -1, dtype=np.int64)
        ys, xs = np.nonzero(free)
        self.index[ys, xs] = np.arange(len(ys))
        right = free[:, :-1] & free[:, 1:]
        up = free[:-1, :] & free[1:, :]
        a = np.concatenate([self.index[:, :-1][right], self.index[:-1, :][up]])
        b = np.concatenate([self.index[:, 1:][right], self.index[1:, :][up]])
        n = len(ys)
        self.graph = csr_matrix((np.ones(2 * len(a)), (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(n, n))

    def __call__(self, sources: list[tuple[int, int]]) -> np.ndarray:
        out = np.full((len(sources), *self.shape), -1, dtype=np.int64)
        idx = np.array([self.index[y, x] for x, y in sources], dtype=np.int64)
        if not len(idx) or (idx < 0).any():
            raise ValueError(f"hop sources must be free cells: {sources}")
        dist = shortest_path(self.graph, unweighted=True, directed=False, indices=idx)
        dist = np.where(np.isfinite(dist), dist, -1).astype(np.int64)
        ys, xs = np.nonzero(self.index >= 0)
        out[:, ys, xs] = dist[:, self.index[ys, xs]]
        return out


def bottlenecks(free: np.ndarray, min_share: float = 0.15) -> set[tuple[int, int]]:
    """Cut cells that split the free cells into two sizeable parts (a door, a bridge, one road between districts).

    A cell is a bottleneck when removing it leaves a part holding at least ``min_share`` of
    the other cells on each side, so the stub of a dead end is not one. Tarjan's
    articulation points with subtree sizes, iterative (grids of a thousand cells would
    exceed Python's recursion limit).

    Args:
        free: connected free cells.
        min_share: least share of the remaining cells on the smaller side.
    Returns:
        set of (x, y) cells.

    Shapes:
        free: [h, w] bool
    """
    h, w = free.shape
    cells = [(int(x), int(y)) for y, x in zip(*np.nonzero(free))]
    if len(cells) < 3:
        return set()
    least = max(1.0, min_share * (len(cells) - 1))
    disc: dict = {}
    low: dict = {}
    size: dict = {}
    found: set = set()
    root = cells[0]
    disc[root] = low[root] = 0
    size[root] = 1
    stack = [(root, None, iter(STEPS))]
    while stack:
        cell, parent, steps = stack[-1]
        for dx, dy in steps:
            nxt = (cell[0] + dx, cell[1] + dy)
            if not (0 <= nxt[0] < w and 0 <= nxt[1] < h and free[nxt[1], nxt[0]]):
                continue
            if nxt not in disc:
                disc[nxt] = low[nxt] = len(disc)
                size[nxt] = 1
                stack.append((nxt, cell, iter(STEPS)))
                break
            if nxt != parent:
                low[cell] = min(low[cell], disc[nxt])
        else:
            stack.pop()
            if parent is None:
                continue
            low[parent] = min(low[parent], low[cell])
            size[parent] += size[cell]
            # The child's subtree hangs on the parent alone: cutting the parent separates it.
            if low[cell] >= disc[parent] and least <= size[cell] <= len(cells) - 1 - least:
                found.add(parent)
    return found


def degree(free: np.ndarray) -> np.ndarray:
    """Free 4-neighbours of each cell. Shapes: free [h, w] bool -> [h, w] int64."""
    return neighbour_free(free.T).sum(0).T.astype(np.int64)


def straight_runs(free: np.ndarray) -> list[list[tuple[int, int]]]:
    """Maximal straight runs of road cells with no side branch.

    A run along a row holds free cells whose N and S neighbours are filled (so it ends at
    junctions, walls or dead ends); columns likewise. Returns lists of (x, y) cells.

    Shapes:
        free: [h, w] bool
    """
    east, north, west, south = neighbour_free(free.T)  # indexed [x, y]
    runs = []
    for plain, swap in ((free & ~north.T & ~south.T, False), (free.T & ~east & ~west, True)):
        for r, row in enumerate(np.pad(plain, ((0, 0), (1, 1))).astype(np.int8)):
            edges = np.flatnonzero(np.diff(row))
            for c0, c1 in zip(edges[::2], edges[1::2]):
                runs.append([(r, c) if swap else (c, r) for c in range(int(c0), int(c1))])
    return runs


def edit_runs(rng: np.random.Generator, free: np.ndarray, locked: np.ndarray, removal_prob: float,
              dead_end_prob: float, min_loops: int) -> np.ndarray:
    """Fill some straight runs of road (merged buildings, T-junctions, corners) and cut others into dead ends.

    Runs are visited in a random order; each is filled with ``removal_prob``, or with
    ``dead_end_prob`` loses a random part at one end. Runs touching ``locked`` cells are kept.

    Args:
        rng: the only source of randomness.
        free: free cells (not changed).
        locked: cells no edit may touch (a bottleneck's one road).
        removal_prob, dead_end_prob: chances per run.
        min_loops: least independent cycles an edit must leave.
    Returns:
        the edited free cells.

    Shapes:
        free, locked: [h, w] bool -> [h, w] bool
    """
    runs = straight_runs(free)
    for k in rng.permutation(len(runs)):
        run = runs[k]
        if any(locked[y, x] for x, y in run):
            continue
        u = rng.random()
        if u < removal_prob:
            cut = run
        elif u < removal_prob + dead_end_prob and len(run) >= 2:
            keep = int(rng.integers(1, len(run)))
            cut = run[keep:] if rng.random() < 0.5 else run[:-keep]
        else:
            continue
        trial = free.copy()
        for x, y in cut:
            trial[y, x] = False
        # Only edits that keep one connected component are taken (no unreachable pockets),
        # and enough loops: a tree of roads is one corridor in disguise, with no route choice.
        if connected(trial) and loops(trial) >= min_loops:
            free = trial
    return free


def merge_rectangles(filled: np.ndarray) -> list[list[int]]:
    """Cover filled cells by few disjoint rectangles: greedy row runs grown upwards.

    Args:
        filled: True = obstacle cell.
    Returns:
        list of [x0, y0, x1, y1] in blocks (plain ints, even), disjoint, covering filled.

    Shapes:
        filled: [h, w] bool (cells)
    """
    ch, cw = filled.shape
    done = np.zeros_like(filled)
    rects = []
    for y in range(ch):
        x = 0
        while x < cw:
            if not filled[y, x] or done[y, x]:
                x += 1
                continue
            open_run = filled[y, x:] & ~done[y, x:]
            x1 = x + (int(np.argmin(open_run)) if not open_run.all() else len(open_run))
            y1 = y + 1
            while y1 < ch and filled[y1, x:x1].all() and not done[y1, x:x1].any():
                y1 += 1
            done[y:y1, x:x1] = True
            rects.append([2 * x, 2 * y, 2 * x1, 2 * y1])
            x = x1
    return rects


def make_layout(free: np.ndarray, sites: dict[tuple[int, int], str]) -> Layout:
    """A Layout from ``[y, x]`` free cells and a site → kind map, sites in sorted order.

    Shapes:
        free: [h, w] bool -> Layout.cells [w, h]
    """
    ordered = sorted(sites)
    return Layout(cells=np.ascontiguousarray(free.T), sites=np.array(ordered, dtype=np.int64).reshape(-1, 2),
                  kinds=tuple(sites[c] for c in ordered))
