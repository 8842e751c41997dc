"""Family ``roads``: Manhattan road grids of varied block spacing, with streets and avenues.

Each map draws a spacing (small, medium or large buildings) and a share of avenues: roads two
cells wide (four blocks: two lanes each way, driven as junction cells by the expert) among
streets one cell wide (two blocks). Then, as in v1, some street segments are filled (merged
buildings, T-junctions, corners) or cut (dead ends), and a map may be split into two districts
joined by a single road, the bottleneck. Every edit keeps the free cells connected and keeps a
loop. Sites: gates where roads meet the map edge, dead ends, and kerbs (street cells in the
middle of the map, so that big maps also have inner origins and destinations).
"""

from __future__ import annotations

import numpy as np

from sim.generator.grid import connected, degree, edit_runs, loops, make_layout
from sim.generator.layout import Layout

# Building sides in cells (a cell is 2×2 blocks), per spacing drawn for the map.
SPACINGS = ((1, 3), (2, 4), (3, 6))
REMOVAL_PROB = 0.2
DEAD_END_PROB = 0.1
DISTRICTS_PROB = 0.3
KERBS_PER_CELL = 1 / 40


def layout(rng: np.random.Generator, width: int, height: int) -> Layout | None:
    """Draw a road grid on a ``width × height`` map (blocks, even); None when the lines do not fit.

    Shapes:
        -> Layout.cells [width/2, height/2]
    """
    cw, ch = width // 2, height // 2
    lo, hi = SPACINGS[int(rng.integers(len(SPACINGS)))]
    wide = float(rng.choice([0.0, 0.25, 0.5]))
    xroads, yroads = _lines(rng, cw, lo, hi, wide), _lines(rng, ch, lo, hi, wide)
    if xroads is None or yroads is None:
        return None
    free = np.zeros((ch, cw), dtype=bool)  # [y, x]
    for start, size in xroads:
        free[:, start:start + size] = True
    for start, size in yroads:
        free[start:start + size, :] = True
    locked = np.zeros_like(free)
    if rng.random() < DISTRICTS_PROB:
        along_x = rng.random() < 0.5
        _districts(rng, free if along_x else free.T, locked if along_x else locked.T,
                   xroads if along_x else yroads)
    free = edit_runs(rng, free, locked, REMOVAL_PROB, DEAD_END_PROB, min_loops=1)
    if not connected(free) or loops(free) < 1:
        return None
    return _with_sites(rng, free)


def _lines(rng: np.random.Generator, n: int, lo: int, hi: int, wide: float) -> list[tuple[int, int]] | None:
    """Roads across an axis of n cells as (first cell, width in cells), buildings of lo..hi cells between."""
    roads = [(0, 1)] if rng.random() < 0.4 else []
    pos = 1 if roads else 0
    while pos < n:
        start, pos = pos, pos + int(rng.integers(lo, hi + 1))
        size = 2 if rng.random() < wide else 1
        if pos + size > n:
            # The last building runs into the wall; it must still be a legal size.
            return roads if n - start >= lo and len(roads) >= 2 else None
        roads.append((pos, size))
        pos += size
    return roads if len(roads) >= 2 else None


def _districts(rng: np.random.Generator, free: np.ndarray, locked: np.ndarray, lines: list[tuple[int, int]]) -> None:
    """Fill one band of buildings across the map but for one crossing road, in place (views [y, x] or [x, y]).

    The band lies between two consecutive roads along the second axis; its kept crossing is
    locked so that later edits cannot cut the districts apart.
    """
    if len(lines) < 2:
        return
    i = int(rng.integers(len(lines) - 1))
    band = slice(lines[i][0] + lines[i][1], lines[i + 1][0])
    rows = np.flatnonzero(free[:, band].all(axis=1))
    if band.start >= band.stop or len(rows) < 2:
        return
    keep = int(rng.choice(rows))
    free[rows, band] = False
    free[keep, band] = True
    locked[keep, band] = True


def _with_sites(rng: np.random.Generator, free: np.ndarray) -> Layout | None:
    """Gates on the map edge, dead ends, and a few kerbs inside."""
    ch, cw = free.shape
    deg = degree(free)
    sites: dict[tuple[int, int], str] = {}
    for y, x in zip(*np.nonzero(free)):
        if deg[y, x] == 1:
            sites[(int(x), int(y))] = "dead_end"
        elif x in (0, cw - 1) or y in (0, ch - 1):
            sites[(int(x), int(y))] = "gate"
    inner = [(int(x), int(y)) for y, x in zip(*np.nonzero(free)) if (int(x), int(y)) not in sites
             and 0 < x < cw - 1 and 0 < y < ch - 1 and deg[y, x] == 2]
    count = min(len(inner), max(2, round(KERBS_PER_CELL * int(free.sum()))))
    for k in rng.choice(len(inner), size=count, replace=False) if inner else ():
        sites[inner[k]] = "kerb"
    if len(sites) < 4:
        return None
    return make_layout(free, sites)

