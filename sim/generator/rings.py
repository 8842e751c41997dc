"""Family ``rings``: ring roads, concentric or side by side, joined by spokes.

Two plans, drawn per map:

- *concentric*: up to three nested rectangular rings (one or two cells wide), the outermost
  along the walls or set in from them; spokes cross each band of buildings between two rings
  (two to four, on different sides), and gate roads run from an inset outer ring to the walls.
- *side by side*: the map cut into a grid of two to nine panels, a ring in each (sometimes
  with an inner ring and spokes), neighbouring rings joined by one or two connectors: the
  squeeze between districts.

Sites: gates (free cells on the map's edge) and hubs (cells of the innermost rings), so that
flows run between the edge and the centres and from one ring to another.
"""

from __future__ import annotations

import numpy as np

from sim.generator.grid import connected, make_layout
from sim.generator.layout import Layout

# Sides of a ring's rectangle, as (axis, end): axis 0 = x, end 0 = low side.
_SIDES = ((0, 1), (1, 1), (0, 0), (1, 0))  # E, N, W, S
CONCENTRIC_PROB = 0.6
INNER_RING_PROB = 0.5
PLAZA_PROB = 0.3
PLAZA_MAX_CELLS = 16


def layout(rng: np.random.Generator, width: int, height: int) -> Layout | None:
    """Draw rings on a ``width × height`` map (blocks, even); None when they do not fit.

    Shapes:
        -> Layout.cells [width/2, height/2]
    """
    cw, ch = width // 2, height // 2
    free = np.zeros((cw, ch), dtype=bool)  # [x, y] while drawing; rectangles are (x0, y0, x1, y1), half-open
    if rng.random() < CONCENTRIC_PROB:
        innermost = _concentric(rng, free, (0, 0, cw, ch))
    else:
        innermost = _side_by_side(rng, free)
    if not innermost or not connected(free):
        return None
    sites: dict[tuple[int, int], str] = {}
    for rect, size in innermost:
        for x, y in _ring_cells(rect, size):
            sites[(x, y)] = "hub"
    edge = np.zeros_like(free)
    edge[[0, -1], :] = edge[:, [0, -1]] = True
    for x, y in zip(*np.nonzero(free & edge)):
        sites[(int(x), int(y))] = "gate"
    kinds = set(sites.values())
    return make_layout(free.T, sites) if len(sites) >= 4 and len(kinds) == 2 else None


def _concentric(rng: np.random.Generator, free: np.ndarray, area: tuple, max_rings: int = 3) -> list:
    """Nested rings inside ``area``, spokes between them, gates from the outer one to the area's walls.

    Returns:
        [(rect, width)] of the innermost ring, or [] when not even one ring fits.
    """
    x0, y0, x1, y1 = area
    side = min(x1 - x0, y1 - y0)
    inset = int(rng.integers(0, min(2, (side - 3) // 2) + 1)) if side >= 3 else 0
    rect = (x0 + inset, y0 + inset, x1 - inset, y1 - inset)
    rings = []
    for _ in range(int(rng.integers(min(2, max_rings), max_rings + 1))):
        size = 2 if rng.random() < 0.35 else 1
        if min(rect[2] - rect[0], rect[3] - rect[1]) < 2 * size + 1:
            size = 1
            if min(rect[2] - rect[0], rect[3] - rect[1]) < 3:
                break
        rings.append((rect, size))
        # Wider bands of buildings between the rings of a big map.
        gap = int(rng.integers(1, max(3, side // 8) + 1))
        rect = tuple(v + s * (size + gap) for v, s in zip(rect, (1, 1, -1, -1)))
    if not rings:
        return []
    for rect, size in rings:
        _draw_ring(free, rect, size)
    for (outer, size), (inner, _) in zip(rings, rings[1:]):
        for axis, end in _pick_sides(rng, int(rng.integers(2, 5))):
            _spoke(rng, free, outer, size, inner, axis, end)
    if inset:
        for axis, end in _pick_sides(rng, int(rng.integers(1, 5))):
            _gate(rng, free, rings[0][0], axis, end, area)
    (a0, b0, a1, b1), size = rings[-1]
    if (a1 - a0 - 2 * size) * (b1 - b0 - 2 * size) <= PLAZA_MAX_CELLS and rng.random() < PLAZA_PROB:
        # A small plaza inside the innermost ring: an open square where flows meet.
        free[a0 + size:a1 - size, b0 + size:b1 - size] = True
    return [rings[-1]]


def _side_by_side(rng: np.random.Generator, free: np.ndarray) -> list:
    """A grid of panels (two or more, each at least 6 cells a side), a ring (or nested rings) in each, neighbours joined."""
    most = [min(3, n // 6) for n in free.shape]
    if max(most) < 2 or min(most) < 1:
        return []
    counts = [int(rng.integers(1, m + 1)) for m in most]
    if counts == [1, 1]:
        counts[int(np.argmax(most))] = 2
    cuts = [np.linspace(0, n, k + 1).round().astype(int) for n, k in zip(free.shape, counts)]
    innermost, areas = [], {}
    for i in range(counts[0]):
        for j in range(counts[1]):
            areas[i, j] = (cuts[0][i], cuts[1][j], cuts[0][i + 1], cuts[1][j + 1])
            rings = _concentric(rng, free, areas[i, j], max_rings=2 if rng.random() < INNER_RING_PROB else 1)
            if not rings:
                return []
            innermost += rings
    # Connectors to the panels east and north: dug from a free cell of one until they meet
    # a free cell of the next.
    for (i, j), area in areas.items():
        for axis, last in ((0, i == counts[0] - 1), (1, j == counts[1] - 1)):
            for _ in range(0 if last else int(rng.integers(1, 3))):
                _connect(rng, free, area, axis)
    return innermost


def _pick_sides(rng: np.random.Generator, count: int) -> list[tuple[int, int]]:
    return [_SIDES[i] for i in rng.permutation(4)[:count]]


def _ring_cells(rect: tuple, size: int) -> list[tuple[int, int]]:
    x0, y0, x1, y1 = rect
    return [(x, y) for x in range(x0, x1) for y in range(y0, y1)
            if min(x - x0, x1 - 1 - x, y - y0, y1 - 1 - y) < size]


def _draw_ring(free: np.ndarray, rect: tuple, size: int) -> None:
    for x, y in _ring_cells(rect, size):
        free[x, y] = True


def _dig(free: np.ndarray, cell: tuple[int, int], step: tuple[int, int], to_wall: bool = False) -> bool:
    """Free the cells after ``cell`` along ``step`` up to the next free one (or the wall, if ``to_wall``).

    Returns:
        whether the road was dug; nothing changes otherwise.
    """
    w, h = free.shape
    x, y = cell
    path = []
    while True:
        x, y = x + step[0], y + step[1]
        inside = 0 <= x < w and 0 <= y < h
        if not inside or free[x, y]:
            if inside or to_wall:
                for px, py in path:
                    free[px, py] = True
            return bool(path) and (inside or to_wall)
        path.append((x, y))


def _spoke(rng: np.random.Generator, free: np.ndarray, outer: tuple, size: int, inner: tuple,
           axis: int, end: int) -> None:
    """A straight road from the outer ring's inner edge on one side to the inner ring."""
    other = 1 - axis
    lo, hi = inner[other] + 1, inner[other + 2] - 1  # off the inner ring's corners
    if lo >= hi:
        return
    cell = [0, 0]
    cell[other] = int(rng.integers(lo, hi))
    cell[axis] = outer[axis + 2] - size if end else outer[axis] + size - 1
    step = [0, 0]
    step[axis] = -1 if end else 1
    _dig(free, tuple(cell), tuple(step))


def _gate(rng: np.random.Generator, free: np.ndarray, ring: tuple, axis: int, end: int, area: tuple) -> None:
    """A road from the ring's outer edge on one side straight to the wall (or to whatever it meets)."""
    other = 1 - axis
    lo, hi = ring[other] + 1, ring[other + 2] - 1
    if lo >= hi:
        return
    cell = [0, 0]
    cell[other] = int(rng.integers(lo, hi))
    cell[axis] = ring[axis + 2] - 1 if end else ring[axis]
    step = [0, 0]
    step[axis] = 1 if end else -1
    _dig(free, tuple(cell), tuple(step), to_wall=True)


def _connect(rng: np.random.Generator, free: np.ndarray, left: tuple, axis: int) -> None:
    """A connector from the last free cell of a panel's row (or column) toward the next panel."""
    other = 1 - axis
    for _ in range(20):
        line = int(rng.integers(left[other] + 1, left[other + 2] - 1))
        cells = [c for c in range(left[axis], left[axis + 2])
                 if free[(c, line) if axis == 0 else (line, c)]]
        if cells:
            start = (cells[-1], line) if axis == 0 else (line, cells[-1])
            step = (1, 0) if axis == 0 else (0, 1)
            if _dig(free, start, step):
                return
