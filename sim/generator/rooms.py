"""Family ``rooms``: an office or lab floor, rooms joined by one-cell doors (DESIGN §9).

The map is split, binary-space-partition style, into rectangular rooms separated by walls one
cell thick, sometimes around a corridor spine that runs the map's length (through the middle,
rooms on both sides, or along a wall). Rooms are joined to neighbours by doors of one cell, two
blocks wide: real bottlenecks. A random spanning tree of the room graph (doors to the spine
first, as on a floor where every room opens onto the corridor) keeps the floor one component;
further doors between neighbours make loops, so flows can choose.

Per map the drawing varies: whether there is a spine, its width (1 or 2 cells) and place, the
largest room side (so the number of rooms scales with the map), how often rooms smaller than
that are split further, the share of extra doors, and second doors on long walls.

Sites: ``"room"`` at every room's centre (and a corner of large rooms), ``"door"`` in the room
cell beside each door.
"""

from __future__ import annotations

import numpy as np

from sim.generator._cells import assemble, doorways, family_layout, join, spaced
from sim.generator.layout import Layout

MIN_ROOM = 2  # cells: a room one cell wide is a corridor, not a room
SPINE_PROB = 0.5
WIDE_SPINE_PROB = 0.25
LONG_WALL = 8  # cells of shared wall above which a pair of rooms may get a second door
SECOND_DOOR_PROB = 0.3


def draw(rng: np.random.Generator, cw: int, ch: int) -> Layout | None:
    """Rooms on a ``cw × ch`` cell grid in the canonical frame (a spine, if any, runs along x).

    Returns:
        the layout, or None when not even one room fits.
    """
    if cw < MIN_ROOM or ch < MIN_ROOM:
        return None
    spine = _spine(rng, ch) if rng.random() < SPINE_PROB else None
    regions = [(0, 0, cw, ch)]
    if spine is not None:
        y0, y1 = spine
        regions = [r for r in ((0, 0, cw, y0 - 1), (0, y1 + 1, cw, ch)) if r[3] > r[1]]
    # The largest room side grows with the map, so a large floor has many rooms, not huge ones.
    short = min(cw, ch)
    max_side = int(rng.integers(max(3, short // 6), min(10, max(4, short // 2)) + 1))
    split_more = float(rng.uniform(0.0, 0.3))
    rooms = [room for region in regions for room in _split(rng, region, max_side, split_more)]
    rects = ([(0, spine[0], cw, spine[1])] if spine is not None else []) + rooms

    labels = np.full((cw, ch), -1, dtype=np.int64)
    for k, (x0, y0, x1, y1) in enumerate(rects):
        labels[x0:x1, y0:y1] = k
    cells = labels >= 0
    found = doorways(labels, cells)
    is_spine = np.array([spine is not None and 0 in pair for pair, _ in found], dtype=bool)
    opened = join(rng, [pair for pair, _ in found], len(rects), float(rng.uniform(0.15, 0.5)),
                  priority=~is_spine)
    door_sites = []
    for k in opened:
        candidates = found[k][1]  # one straight run of wall, in order along it
        # A door at the very end of a wall would read as a gap at the room's corner.
        if len(candidates) >= 3:
            candidates = candidates[1:-1]
        count = 2 if len(candidates) >= LONG_WALL and rng.random() < SECOND_DOOR_PROB else 1
        for door in spaced(rng, candidates, 3)[:count]:
            cells[door[0], door[1]] = True
            door_sites.append(_beside(rng, labels, door, spine_label=0 if spine is not None else -1))
    first = 1 if spine is not None else 0
    return assemble(cells, [("room", _room_sites(rng, rects[first:])), ("door", np.array(door_sites))])


def _spine(rng: np.random.Generator, ch: int) -> tuple[int, int] | None:
    """Rows ``[y0, y1)`` of a corridor along x, with room for rooms on at least one side."""
    width = 2 if ch >= 10 and rng.random() < WIDE_SPINE_PROB else 1
    # Each side is either the map's wall or a wall row and at least MIN_ROOM rows of rooms.
    fits = [y0 for y0 in range(ch - width + 1)
            if (y0 == 0 or y0 >= MIN_ROOM + 1) and (y0 + width == ch or ch - y0 - width >= MIN_ROOM + 1)
            and not (y0 == 0 and y0 + width == ch)]
    if not fits:
        return None
    middle = [y0 for y0 in fits if 0 < y0 and y0 + width < ch]
    pool = middle if middle and rng.random() < 0.7 else fits
    y0 = int(pool[int(rng.integers(len(pool)))])
    return y0, y0 + width


def _split(rng: np.random.Generator, rect: tuple[int, int, int, int], max_side: int,
           split_more: float) -> list[tuple[int, int, int, int]]:
    """Rooms ``(x0, y0, x1, y1)`` that tile ``rect`` with one-cell walls between them (BSP)."""
    x0, y0, x1, y1 = rect
    sides = np.array([x1 - x0, y1 - y0])
    splittable = sides >= 2 * MIN_ROOM + 1
    if not splittable.any():
        return [rect]
    longest = int(np.max(np.where(splittable, sides, 0)))
    if longest <= max_side and rng.random() >= split_more:
        return [rect]
    # Cut across the longer side mostly, so rooms stay roughly square.
    axis = int(np.argmax(np.where(splittable, sides, -1)))
    if splittable.all() and rng.random() < 0.2:
        axis = 1 - axis
    # The wall falls near the middle, so that rooms come in similar sizes, not slivers beside halls.
    cut = int(np.clip(round(sides[axis] * rng.uniform(0.3, 0.7)), MIN_ROOM, sides[axis] - MIN_ROOM - 1))
    if axis == 0:
        parts = (x0, y0, x0 + cut, y1), (x0 + cut + 1, y0, x1, y1)
    else:
        parts = (x0, y0, x1, y0 + cut), (x0, y0 + cut + 1, x1, y1)
    return [room for part in parts for room in _split(rng, part, max_side, split_more)]


def _beside(rng: np.random.Generator, labels: np.ndarray, door: np.ndarray, spine_label: int) -> np.ndarray:
    """The room cell beside a door, on the side away from the spine (else either side)."""
    a, b = int(door[0]), int(door[1])
    across = [(a - 1, b), (a + 1, b)] if a > 0 and labels[a - 1, b] >= 0 else [(a, b - 1), (a, b + 1)]
    rooms = [c for c in across if labels[c] != spine_label]
    pick = rooms[0] if len(rooms) == 1 else across[int(rng.integers(2))]
    return np.array(pick, dtype=np.int64)


def _room_sites(rng: np.random.Generator, rooms: list[tuple[int, int, int, int]]) -> np.ndarray:
    """Each room's centre cell, and one random corner of rooms of 9 cells or more.

    Shapes:
        -> [K, 2] int64
    """
    sites = []
    for x0, y0, x1, y1 in rooms:
        sites.append(((x0 + x1 - 1) // 2, (y0 + y1 - 1) // 2))
        if (x1 - x0) * (y1 - y0) >= 9:
            corner = rng.integers(2, size=2)
            sites.append((x1 - 1 if corner[0] else x0, y1 - 1 if corner[1] else y0))
    return np.array(sites, dtype=np.int64).reshape(-1, 2)


layout = family_layout(draw, "A rooms floor")
