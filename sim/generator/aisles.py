"""Family ``aisles``: a warehouse floor of parallel racks and the aisles between them (DESIGN §9).

In the canonical frame racks are rows of filled cells, one cell thick, running along x; the
aisles between them are one cell (two blocks) wide, sometimes two. A main aisle runs along the
west wall across the rack ends, sometimes a second along the east wall (else the aisles end at
the wall: dead ends, as in a real rack field), sometimes a dock row along the south wall. Cross
aisles cut through all racks at regular, slightly jittered intervals. The floor is turned at
random, so racks run along x or y and the main aisle lies along any wall.

Per map the drawing varies: main aisle width (1 or 2 cells), whether there is a far main aisle
and a dock row, whether the first rack stands against the wall, the share of two-cell aisles,
and the number of cross aisles (0 up to about one per four cells of rack, which sets the rack
length).

Sites: ``"bay"`` in aisles next to a rack (pick faces, thinned to every few cells) and
``"station"`` in the main aisles and the dock row along the map's wall (pick/drop stations,
docks).
"""

from __future__ import annotations

import numpy as np

from sim.generator._cells import assemble, family_layout, spaced
from sim.generator.layout import Layout

WIDE_MAIN_PROB = 0.3
FAR_MAIN_PROB = 0.5
DOCK_PROB = 0.35
MIN_SEGMENT = 2  # cells of rack between two cross aisles


def draw(rng: np.random.Generator, cw: int, ch: int) -> Layout | None:
    """Racks on a ``cw × ch`` cell grid in the canonical frame (racks along x, main aisle west).

    Returns:
        the layout, or None when not even one rack with its aisle fits.
    """
    main = 2 if cw >= 16 and rng.random() < WIDE_MAIN_PROB else 1
    far = cw >= 10 and rng.random() < FAR_MAIN_PROB
    dock = ch >= 8 and rng.random() < DOCK_PROB
    x0, x1, y0 = main, cw - int(far), int(dock)
    if x1 - x0 < MIN_SEGMENT or ch - y0 < 2:
        return None
    cells = np.ones((cw, ch), dtype=bool)
    for y in _rack_rows(rng, y0, ch, against_wall=dock or rng.random() < 0.5):
        cells[x0:x1, y] = False
    cells[_cross_aisles(rng, x0, x1), :] = True

    # A bay faces a rack across its aisle: a free cell with a rack cell north or south of it.
    rack = ~cells
    faces = np.zeros_like(cells)
    faces[:, :-1] |= rack[:, 1:]
    faces[:, 1:] |= rack[:, :-1]
    bays = spaced(rng, np.argwhere(cells & faces), int(rng.integers(2, 4)))
    wall = [np.column_stack([np.zeros(ch, dtype=np.int64), np.arange(ch)])]
    if far:
        wall.append(np.column_stack([np.full(ch, cw - 1), np.arange(ch)]))
    if dock:
        wall.append(np.column_stack([np.arange(x0, x1), np.zeros(x1 - x0, dtype=np.int64)]))
    stations = spaced(rng, np.concatenate(wall).astype(np.int64), int(rng.integers(2, 4)))
    return assemble(cells, [("station", stations), ("bay", bays)])


def _rack_rows(rng: np.random.Generator, y0: int, ch: int, against_wall: bool) -> list[int]:
    """Rows of racks from ``y0`` up, alternating with aisles of one (sometimes two) cells."""
    wide = float(rng.choice([0.0, 0.2, 0.4]))
    racks, y, rack_next = [], y0, against_wall or ch - y0 <= 2
    while y < ch:
        if rack_next:
            racks.append(y)
            y += 1
        else:
            y += 2 if rng.random() < wide else 1
        rack_next = not rack_next
    return racks


def _cross_aisles(rng: np.random.Generator, x0: int, x1: int) -> list[int]:
    """Columns of cross aisles through racks spanning ``[x0, x1)``, evenly spaced with jitter."""
    length = x1 - x0
    count = int(rng.integers(0, max(0, (length - MIN_SEGMENT) // 4) + 1))
    edges = np.round(np.linspace(0, length - count, count + 2)).astype(np.int64)
    jitter = rng.integers(-1, 2, size=count)
    columns, x = [], x0
    for k, segment in enumerate(np.diff(edges)):
        if k == count:
            break
        # Jitter moves a cross aisle by a cell while both racks beside it stay MIN_SEGMENT long.
        x += max(MIN_SEGMENT, int(segment + jitter[k]))
        if x1 - x - 1 < MIN_SEGMENT:
            break
        columns.append(x)
        x += 1
    return columns


layout = family_layout(draw, "A warehouse")
