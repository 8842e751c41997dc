"""Family ``mixed``: two or three regions of other kinds, stitched by passages (DESIGN §9).

Users' sites are seldom one kind: an office wing beside a warehouse, a hall beside a street
grid. In the canonical frame the map is cut by a seam along y (one cell thick) into halves, or
by two seams into thirds, or into an L (a seam along y, then a seam along x across one side).
Each region is drawn by another family (rooms, aisles, halls, or a plain street grid drawn
here), each turned at random on its own; regions draw different families while there are
enough. Seams are walls; passages of one cell are cut through them where free cells face each
other across, along a random spanning tree of the regions plus, sometimes, one more pair for a
loop, so the whole map is one component.

Per map the drawing varies: the split (halves, thirds, L) and where the seams fall, each
region's family and everything that family varies, and one or two passages per joined pair.

Sites: the union of the regions' sites, their kinds kept (``"room"``, ``"door"``, ``"bay"``,
``"station"``, ``"wall"``, ``"entrance"``, and ``"street"`` at the street grid's edge).
"""

from __future__ import annotations

import numpy as np

from sim.generator import aisles, halls, rooms
from sim.generator._cells import Draw, assemble, doorways, family_layout, join, oriented, spaced
from sim.generator.layout import Layout

MIN_REGION = 2  # cells along each side of a region
LOOP_PROB = 0.5


def draw(rng: np.random.Generator, cw: int, ch: int) -> Layout | None:
    """Regions of other families on a ``cw × ch`` cell grid in the canonical frame (first seam along y).

    Returns:
        the layout, or None when the map cannot be split or a region found no passage.
    """
    rects = _regions(rng, cw, ch)
    if rects is None:
        return None
    families = [FAMILIES[k] for k in rng.permutation(len(FAMILIES))]
    labels = np.full((cw, ch), -1, dtype=np.int64)
    cells = np.zeros((cw, ch), dtype=bool)
    parts: list[tuple[str, np.ndarray]] = []
    for k, (x0, y0, x1, y1) in enumerate(rects):
        # The region's own family first, then the others, so every region gets some drawing.
        for family in families[k % len(families):] + families[:k % len(families)]:
            region = oriented(rng, x1 - x0, y1 - y0, family)
            if region is not None:
                break
        else:
            return None
        cells[x0:x1, y0:y1] = region.cells
        labels[x0:x1, y0:y1] = k
        parts += [(kind, site[None] + (x0, y0)) for kind, site in zip(region.kinds, region.sites)]
    found = doorways(labels, cells)
    for k in join(rng, [pair for pair, _ in found], len(rects), LOOP_PROB):
        candidates = found[k][1]
        for passage in spaced(rng, candidates, 3)[:int(rng.integers(1, 3))]:
            cells[passage[0], passage[1]] = True
    return assemble(cells, parts)


def streets(rng: np.random.Generator, cw: int, ch: int) -> Layout | None:
    """A plain street grid: one-cell streets between buildings of 1–3 cells.

    Every street along x meets every street along y, so the grid is one component.

    Returns:
        the layout, with ``"street"`` sites at street cells on the grid's edge (where the
        streets meet a seam).
    """
    block = rng.integers(1, 4, size=2)
    xs = np.arange(int(rng.integers(0, min(cw, block[0] + 1))), cw, block[0] + 1)
    ys = np.arange(int(rng.integers(0, min(ch, block[1] + 1))), ch, block[1] + 1)
    cells = np.zeros((cw, ch), dtype=bool)
    cells[xs, :] = True
    cells[:, ys] = True
    edge = np.zeros_like(cells)
    edge[[0, -1], :] = edge[:, [0, -1]] = True
    return assemble(cells, [("street", spaced(rng, np.argwhere(cells & edge), 3))])


FAMILIES: tuple[Draw, ...] = (rooms.draw, aisles.draw, halls.draw, streets)


def _regions(rng: np.random.Generator, cw: int, ch: int) -> list[tuple[int, int, int, int]] | None:
    """Rectangles ``(x0, y0, x1, y1)`` of the regions; the cells between them are seams."""
    if cw < 2 * MIN_REGION + 1:
        return None
    shapes = ["halves"] + ["thirds"] * (cw >= 3 * MIN_REGION + 2) + ["L"] * (ch >= 2 * MIN_REGION + 1)
    shape = shapes[int(rng.integers(len(shapes)))]
    if shape == "thirds":
        first = _cut(rng, cw, parts=3)
        second = first + 1 + _cut(rng, cw - first - 1, parts=2)
        return [(0, 0, first, ch), (first + 1, 0, second, ch), (second + 1, 0, cw, ch)]
    xs = _cut(rng, cw, parts=2)
    if shape == "halves":
        return [(0, 0, xs, ch), (xs + 1, 0, cw, ch)]
    ys = _cut(rng, ch, parts=2)
    return [(0, 0, xs, ch), (xs + 1, 0, cw, ys), (xs + 1, ys + 1, cw, ch)]


def _cut(rng: np.random.Generator, n: int, parts: int) -> int:
    """Where a seam falls on a side of ``n`` cells: near an even share, leaving room for ``parts`` regions."""
    lo, hi = MIN_REGION, n - (parts - 1) * (MIN_REGION + 1)
    share = (n - (parts - 1)) // parts
    return int(np.clip(share + rng.integers(-share // 3, share // 3 + 1), lo, hi))


layout = family_layout(draw, "A mixture of families")
