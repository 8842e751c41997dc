"""Family ``halls``: an open hall with pillars, a few partitions and entrances (DESIGN §9).

A large free area (a factory floor, an atrium, a parking deck). Some of the map's sides carry a
thick outer wall (a band one or two cells deep) that entrances cut through as niches; a side
without a band is the hall's own wall, and its entrances are doorways marked on it. In the
canonical frame up to two partitions stand along y, either from one wall part-way across or
right across with openings. Pillars are single filled cells on a lattice, jittered or not, some
missing. A pillar keeps one free cell all round it (nothing filled in its 3×3 neighbourhood), so
pillars never pinch a passage below one cell or close a pocket, and the hall stays one
component; cells already ensure the minimum width.

Per map the drawing varies: which sides carry a band and how deep, the entrances (count, width
1–2 cells), the partitions (0–2, partial or with 1–2 openings of 1–3 cells), the pillar spacing
along each axis (2–4 cells), the lattice offset, jitter and the share of missing pillars.

Sites: ``"entrance"`` at the outer end of each entrance, ``"wall"`` along the hall's walls,
partitions included (thinned to every few cells).
"""

from __future__ import annotations

import numpy as np

from sim.generator._cells import assemble, beside_walls, family_layout, spaced
from sim.generator.layout import Layout

BAND_PROB = 0.35
WIDE_ENTRANCE_PROB = 0.4
MIN_HALL = 4  # cells of open hall along each axis inside the bands


def draw(rng: np.random.Generator, cw: int, ch: int) -> Layout | None:
    """A hall on a ``cw × ch`` cell grid in the canonical frame (partitions along y).

    Returns:
        the layout (a hall of at least 2×2 cells, bare when too small for bands or pillars).
    """
    if cw < 2 or ch < 2:
        return None
    # Band depth per side W, E, S, N; a side keeps none if the hall would get too small.
    bands = np.where(rng.random(4) < BAND_PROB, 1 + (rng.random(4) < 0.3) * (min(cw, ch) >= 24), 0)
    if cw - bands[0] - bands[1] < MIN_HALL:
        bands[:2] = 0
    if ch - bands[2] - bands[3] < MIN_HALL:
        bands[2:] = 0
    hall = (int(bands[0]), int(bands[2]), cw - int(bands[1]), ch - int(bands[3]))  # x0, y0, x1, y1
    cells = np.zeros((cw, ch), dtype=bool)
    cells[hall[0]:hall[2], hall[1]:hall[3]] = True
    _partitions(rng, cells, hall)
    entrances, niches = _entrances(rng, cells, hall, bands)
    walls = beside_walls(cells)
    walls = walls[~niches[walls[:, 0], walls[:, 1]]]  # a niche is an entrance, not the wall
    wall_sites = spaced(rng, walls, int(rng.integers(3, 5)))
    _pillars(rng, cells, hall)
    return assemble(cells, [("entrance", entrances), ("wall", wall_sites)])


def _partitions(rng: np.random.Generator, cells: np.ndarray, hall: tuple[int, int, int, int]) -> None:
    """Fill up to two walls along y: from one wall part-way across, or right across with openings."""
    x0, y0, x1, y1 = hall
    height = y1 - y0
    room = [x for x in range(x0 + 3, x1 - 3)]  # three cells of hall either side of a partition
    count = int(rng.integers(0, 1 + (x1 - x0 >= 10) + (x1 - x0 >= 20)))
    if not room or height < 5 or count == 0:
        return
    columns = spaced(rng, np.column_stack([room, np.zeros(len(room), dtype=np.int64)]), 4)[:count, 0]
    for x in columns:
        if rng.random() < 0.5:
            # Part-way: at least two cells left open at the far end.
            length = int(np.clip(round(height * rng.uniform(0.4, 0.75)), 2, height - 2))
            rows = np.arange(y0, y0 + length) if rng.random() < 0.5 else np.arange(y1 - length, y1)
            cells[x, rows] = False
        else:
            cells[x, y0:y1] = False
            openings = int(rng.integers(1, 3))
            starts = spaced(rng, np.column_stack([np.arange(y0, y1 - 1), np.zeros(height - 1, dtype=np.int64)]),
                            4)[:openings, 0]
            for start in starts:
                cells[x, start:min(y1, start + int(rng.integers(1, 4)))] = True


def _entrances(rng: np.random.Generator, cells: np.ndarray, hall: tuple[int, int, int, int],
               bands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cut entrances: niches through the bands, doorways marked on the sides without one.

    Returns:
        the entrance sites (each the cell at the map's edge) [K, 2] int64, and the niche cells
        [W, H] bool, which are free but not the hall's wall.
    """
    cw, ch = cells.shape
    x0, y0, x1, y1 = hall
    niches = np.zeros_like(cells)
    sites = []
    # Per side: the cells along it at the map's edge, and the step inward.
    sides = [(np.column_stack([np.zeros(y1 - y0, dtype=np.int64), np.arange(y0, y1)]), (1, 0)),
             (np.column_stack([np.full(y1 - y0, cw - 1), np.arange(y0, y1)]), (-1, 0)),
             (np.column_stack([np.arange(x0, x1), np.zeros(x1 - x0, dtype=np.int64)]), (0, 1)),
             (np.column_stack([np.arange(x0, x1), np.full(x1 - x0, ch - 1)]), (0, -1))]
    # One or two entrances through each band, at most one doorway on each open side, two at least.
    counts = np.where(bands > 0, rng.integers(1, 3, size=4), rng.integers(0, 2, size=4))
    while counts.sum() < 2:
        counts[int(rng.integers(4))] += 1
    for (edge, step), depth, count in zip(sides, bands, counts):
        step, depth = np.asarray(step), int(depth)
        open_ = cells[tuple((edge + step * depth).T)]  # the hall cell a niche would lead into
        for site in spaced(rng, edge[open_], 4)[:count]:
            sites.append(site)
            # Some niches are two cells wide, where the cell beside also leads into the hall.
            for k in range(2 if depth and rng.random() < WIDE_ENTRANCE_PROB else 1):
                cell = site + k * step[::-1]
                inward = cell + step * depth
                if k and not (0 <= inward[0] < cw and 0 <= inward[1] < ch and cells[tuple(inward)]):
                    break
                for d in range(depth):
                    niches[tuple(cell + step * d)] = True
    cells |= niches
    return np.array(sites, dtype=np.int64).reshape(-1, 2), niches


def _pillars(rng: np.random.Generator, cells: np.ndarray, hall: tuple[int, int, int, int]) -> None:
    """Fill single-cell pillars on a jittered lattice, each with a free 3×3 neighbourhood."""
    cw, ch = cells.shape
    x0, y0, x1, y1 = hall
    spacing = rng.integers(2, 5, size=2)
    if rng.random() < 0.6:
        spacing[1] = spacing[0]
    jitter = rng.random() < 0.5 and spacing.min() >= 3
    missing = float(rng.uniform(0.0, 0.25))
    xs = np.arange(x0 + 1 + rng.integers(0, spacing[0]), x1 - 1, spacing[0])
    ys = np.arange(y0 + 1 + rng.integers(0, spacing[1]), y1 - 1, spacing[1])
    for x in xs:
        for y in ys:
            a, b = np.array([x, y]) + (rng.integers(-1, 2, size=2) if jitter else 0)
            if rng.random() < missing or not (1 <= a < cw - 1 and 1 <= b < ch - 1):
                continue
            if cells[a - 1:a + 2, b - 1:b + 2].all():
                cells[a, b] = False


layout = family_layout(draw, "An open hall with pillars")
