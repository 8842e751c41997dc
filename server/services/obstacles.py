"""Obstacles merged to their union before any build, so that the build costs what the shape does.

The visibility graph and its block tables grow with the number of rectangles and corners, not
with the occupied area: 200 copies of one obstacle would cost 200 times what one does. Corners
are on the block grid (validation), so the union is exactly the occupied blocks, and a few
rectangles re-emitted from them describe the same free space (same blocks, same SD).
"""

from __future__ import annotations

import numpy as np

from sim.blocks import occupancy


def rectangles(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the occupied blocks with disjoint rectangles, greedily (widest run first, then grown up).

    Args:
        occupied: [W, H] bool, ``occupied[i, j]`` for block ``(i, j)``.

    Returns:
        ``(x0, y0, x1, y1)`` rectangles, disjoint, whose union is the occupied blocks.
    """
    left = occupied.copy()
    width, height = left.shape
    out = []
    for j in range(height):
        i = 0
        while i < width:
            if not left[i, j]:
                i += 1
                continue
            i1 = i
            while i1 < width and left[i1, j]:
                i1 += 1
            j1 = j + 1
            while j1 < height and left[i:i1, j1].all():
                j1 += 1
            left[i:i1, j:j1] = False
            out.append((i, j, i1, j1))
            i = i1
    return out


def merged(spec):
    """``spec`` itself when no two obstacles overlap, else a copy whose obstacles are their union.

    Obstacles overlap exactly when their areas add up to more than the blocks they occupy
    (integer corners), a test linear in the obstacles; non-overlapping ones are kept as given,
    so a map's file comes back as it was uploaded.
    """
    rects = spec.obstacle_array()
    occupied = occupancy(spec.width, spec.height, rects)
    area = float(((rects[:, 2] - rects[:, 0]) * (rects[:, 3] - rects[:, 1])).sum())
    if area <= occupied.sum():
        return spec
    union = tuple(tuple(float(v) for v in r) for r in rectangles(occupied))
    return spec.model_copy(update={"obstacles": union})
