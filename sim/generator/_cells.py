"""Cell-grid helpers shared by the rooms, aisles, halls and mixed families.

All of them draw on the cell grid of :mod:`sim.generator.layout`: ``cells[a, b]`` is the 2×2-block
cell with lower-left block ``(2a, 2b)``, True where free. Each family draws in one canonical frame
(racks along x, a spine along x, partitions along y) and :func:`oriented` turns the drawing by a
random symmetry of the rectangle, so orientation varies without a second copy of the drawing code.
Rooms and mixed maps are both "regions split by one-cell walls, joined through doorways", which
:func:`doorways` and :func:`join` serve.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from sim.blocks import components, neighbour_free
from sim.generator.layout import Layout

# The common code places 2-12 groups with long routes between their sites (DESIGN §9).
MIN_SITES = 6

Draw = Callable[[np.random.Generator, int, int], "Layout | None"]


def cell_size(width: int, height: int) -> tuple[int, int]:
    """The cell grid of a ``width × height`` block map: ``(width/2, height/2)``; both must be even."""
    if width % 2 or height % 2 or width < 4 or height < 4:
        raise ValueError(f"map sides must be even and at least 4 blocks, got {width}×{height}")
    return width // 2, height // 2


def connected(cells: np.ndarray) -> bool:
    """True when the free cells are non-empty and one 4-connected component."""
    return bool(cells.any()) and int(components(cells).max()) == 0


def beside_walls(cells: np.ndarray) -> np.ndarray:
    """Free cells with a filled 4-neighbour or the map boundary beside them.

    Shapes:
        cells: [W, H] bool -> [K, 2] int64 cell coordinates, in ``argwhere`` order
    """
    return np.argwhere(cells & ~neighbour_free(cells).all(axis=0)).astype(np.int64)


def spaced(rng: np.random.Generator, candidates: np.ndarray, spacing: int) -> np.ndarray:
    """A random subset of cells at least ``spacing`` apart (Chebyshev), taken greedily.

    Sites packed side by side would give the common code two starts one cell apart; thinning
    keeps them spread while every part of the candidate set stays represented.

    Shapes:
        candidates: [N, 2] int64 -> [M, 2] int64, M <= N, in the order they were taken
    """
    candidates = np.asarray(candidates, dtype=np.int64).reshape(-1, 2)
    if not len(candidates):
        return candidates
    low = candidates.min(axis=0)
    blocked = np.zeros(tuple(candidates.max(axis=0) - low + 1), dtype=bool)  # within spacing of a taken cell
    taken = []
    for k in rng.permutation(len(candidates)):
        a, b = candidates[k] - low
        if not blocked[a, b]:
            taken.append(k)
            blocked[max(0, a - spacing + 1):a + spacing, max(0, b - spacing + 1):b + spacing] = True
    return candidates[taken]


def assemble(cells: np.ndarray, parts: list[tuple[str, np.ndarray]]) -> Layout:
    """A Layout from free cells and sites by kind; a cell named twice keeps its first kind.

    Shapes:
        cells: [W, H] bool; each part's sites: [K, 2] int64
    """
    sites = np.concatenate([np.asarray(s, dtype=np.int64).reshape(-1, 2) for _, s in parts] or
                           [np.zeros((0, 2), dtype=np.int64)])
    kinds = [kind for kind, s in parts for _ in range(len(np.asarray(s).reshape(-1, 2)))]
    _, first = np.unique(sites[:, 0] * cells.shape[1] + sites[:, 1], return_index=True)
    first.sort()
    return Layout(cells, sites[first].copy(), tuple(kinds[k] for k in first))


def oriented(rng: np.random.Generator, cw: int, ch: int, draw: Draw) -> Layout | None:
    """Draw in the canonical frame, then transpose and mirror at random.

    Args:
        rng: the only source of randomness.
        cw, ch: cell grid of the result.
        draw: ``draw(rng, w, h)``, the family's drawing in its canonical frame.

    Returns:
        the drawing on a ``[cw, ch]`` grid, or None when ``draw`` found nothing at that size.
    """
    transpose, flip_x, flip_y = (rng.random(3) < 0.5).tolist()
    drawn = draw(rng, ch, cw) if transpose else draw(rng, cw, ch)
    if drawn is None:
        return None
    cells, sites = drawn.cells, drawn.sites.copy()
    if transpose:
        cells, sites = cells.T, sites[:, ::-1].copy()
    if flip_x:
        cells, sites[:, 0] = cells[::-1], cw - 1 - sites[:, 0]
    if flip_y:
        cells, sites[:, 1] = cells[:, ::-1], ch - 1 - sites[:, 1]
    return Layout(np.ascontiguousarray(cells), sites, drawn.kinds)


def family_layout(draw: Draw, what: str) -> Callable[[np.random.Generator, int, int], Layout | None]:
    """The contract's ``layout(rng, width, height)`` for a family that draws in one canonical frame.

    Args:
        draw: ``draw(rng, cw, ch) -> Layout | None`` on a ``cw × ch`` cell grid.
        what: what the family draws, for the docstring (``"A warehouse"``).
    """
    def layout(rng: np.random.Generator, width: int, height: int) -> Layout | None:
        return fitted(rng, *cell_size(width, height), draw)

    layout.__doc__ = f"""{what} of ``width × height`` blocks (even), turned at random.

    Everything random comes from ``rng``. Returns the layout, or None when nothing fits at this
    size. Shapes: -> cells [width/2, height/2]
    """
    return layout


def fitted(rng: np.random.Generator, cw: int, ch: int, draw: Draw, attempts: int = 20) -> Layout | None:
    """The first turned drawing that the common code can use: one component, sites enough and spread.

    A family draws at random and a few draws can fall short (a mixture whose regions found no
    doorway, a tiny map with too few rooms); drawing again from the same ``rng`` keeps the
    result a pure function of its state.

    Returns:
        a layout whose free cells are connected and whose >= ``MIN_SITES`` sites span at least
        half the map's width or height; None when ``attempts`` draws found none.
    """
    for _ in range(attempts):
        drawn = oriented(rng, cw, ch, draw)
        if drawn is not None and connected(drawn.cells) and len(drawn.sites) >= MIN_SITES:
            span = drawn.sites.max(axis=0) - drawn.sites.min(axis=0)
            if span[0] >= cw // 2 or span[1] >= ch // 2:
                return drawn
    return None


def doorways(labels: np.ndarray, cells: np.ndarray) -> list[tuple[tuple[int, int], np.ndarray]]:
    """Wall cells that would join two regions if opened, grouped by the pair they join.

    A doorway is a wall cell (label -1) whose two opposite neighbours (E and W, or N and S) are
    free cells of two different regions, so opening it makes a one-cell door through a one-cell
    wall: a bottleneck exactly two blocks wide.

    Args:
        labels: region of every cell, -1 on walls.
        cells: free cells.

    Returns:
        ``[((i, j), doors)]`` with ``i < j``, sorted by pair; ``doors`` [K, 2] int64 cells.
    """
    rows = []
    for axis in (0, 1):
        lo = [slice(None), slice(None)]
        mid, hi = list(lo), list(lo)
        lo[axis], mid[axis], hi[axis] = slice(None, -2), slice(1, -1), slice(2, None)
        a, b = labels[tuple(lo)], labels[tuple(hi)]
        ok = (labels[tuple(mid)] < 0) & (a >= 0) & (b >= 0) & (a != b) & cells[tuple(lo)] & cells[tuple(hi)]
        at = np.argwhere(ok)
        at[:, axis] += 1
        rows.append(np.column_stack([np.minimum(a[ok], b[ok]), np.maximum(a[ok], b[ok]), at]))
    found = np.concatenate(rows).astype(np.int64)
    found = found[np.lexsort(found.T[::-1])]
    pairs, starts = np.unique(found[:, :2], axis=0, return_index=True)
    ends = [*starts[1:], len(found)]
    return [((int(i), int(j)), found[s:e, 2:]) for (i, j), s, e in zip(pairs, starts, ends)]


def join(rng: np.random.Generator, pairs: list[tuple[int, int]], count: int, loop_prob: float,
         priority: np.ndarray | None = None) -> list[int]:
    """Which region pairs get doors: a random spanning tree, then extra pairs for loops.

    The tree keeps the regions one component; each pair left out of it is still taken with
    probability ``loop_prob``, so some regions get more than one door and flows can choose.

    Args:
        pairs: region pairs that can be joined (``doorways``'s order).
        count: number of regions.
        loop_prob: chance that a pair outside the tree is joined too.
        priority: optional per-pair rank; lower ranks enter the tree first (e.g. doors to a spine).

    Returns:
        indices into ``pairs`` of the pairs to open, sorted.
    """
    parent = list(range(count))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    rank = np.zeros(len(pairs)) if priority is None else np.asarray(priority, dtype=float)
    chosen = []
    for k in np.lexsort((rng.random(len(pairs)), rank)):
        i, j = root(pairs[k][0]), root(pairs[k][1])
        if i != j:
            parent[i] = j
            chosen.append(int(k))
        elif rng.random() < loop_prob:
            chosen.append(int(k))
    return sorted(chosen)
