"""Exact visibility from many points at once, traced block by block (for ``sim.paths.tables``).

From a target ``t`` the plane is cut into four closed quadrants; in each, a ray is named by
``u = Y / (X + Y)`` in ``[0, 1]`` (``X, Y >= 0`` the coordinates relative to ``t`` with the
quadrant's signs), which grows with the ray's angle. A ray that enters a unit block comes
from the block on its left or the one below (rays are monotone in a quadrant), so the set of
rays that reach a block unblocked, its *window* (a union of ``u`` intervals), follows from its
two neighbours' windows by removing the ``u`` ranges of the obstacle pieces inside them. Blocks
are visited in order of L1 distance from ``t``'s block, one target and quadrant at a time, in
compiled loops (``sim.paths._trace_kernel``); only blocks with a non-empty window are visited,
so the work follows the visible area rather than the map's.

Inside a block, a piece before a cell (left of it or below it, seen from ``t``) blocks exactly
the rays of its ``u`` range on their way to that cell; a piece behind it blocks none of them.
So a cell's visible rays are its window minus the ``u`` ranges of the pieces before it, with no
geometry beyond comparisons. Two obstacle sets are traced at once: rectangles shrunk by
``1e-6`` (closed; they decide which cells see ``t`` at all) and by ``1e-9`` (they decide which
cells see ``t`` with no rectangle near any of their segments, and which points see ``t``).
Decisions within ``delta`` of a tie are reported as ambiguous, for an exact kernel to settle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import sim.paths._trace_kernel as kernel
from sim.paths._trace_kernel import AMBIGUOUS, BLOCKED, VISIBLE
from sim.paths.ragged import GridCsr

__all__ = ["AMBIGUOUS", "BLOCKED", "VISIBLE", "Traced", "trace"]


@dataclass(frozen=True)
class Traced:
    """What ``trace`` found, summed over the quadrants and the cells of each group.

    Attributes:
        group, target: the (cell group, target) pairs where a ray past the 1e-6 rectangles
            reaches some cell, sorted by group, then target.
        whole: every segment from every cell of the group to the target avoids the closed
            1e-9 rectangles.
        unsure: neither ``whole`` nor certainly touching a closed 1e-9 rectangle: a tie within
            ``delta9``, for an exact test to settle.
        point_target, point, point_state: per pair reached, VISIBLE, BLOCKED or AMBIGUOUS
            against the open 1e-9 rectangles (the kernel ``geometry.segment_hits_rect``
            decides ties, and pairs whose quadrant rows disagree).
    """

    group: np.ndarray
    target: np.ndarray
    whole: np.ndarray
    unsure: np.ndarray
    point_target: np.ndarray
    point: np.ndarray
    point_state: np.ndarray


def trace(width: int, height: int, targets: np.ndarray, active: np.ndarray, pieces: GridCsr,
          cells: GridCsr, group_cells: np.ndarray, points: GridCsr | None, symmetric: bool = False,
          delta: float = 1e-10, delta9: float = 1e-14, rows: int = 16) -> Traced:
    """Trace every active target's visibility through the block grid (see the module docstring).

    Args:
        width, height: the grid.
        targets: the points to see from.
        active: which targets to trace (the others see nothing).
        pieces: per block, the parts of the blocking rectangles inside it: rows
            ``(box 1e-9, box 1e-6)``, the first of positive area (the second may be empty).
        cells: per block, the cells whose visibility is asked (inside the block); ``ids`` is
            the group of each cell (the caller's block), numbered below ``len(group_cells)``.
        group_cells: how many cells each group has.
        points: per block, points (in the closed block) whose visibility is asked, or None.
        symmetric: the points are the targets (ids alike): ask each pair from one end only.
        delta, delta9: tolerances in ``u`` below which a decision counts as a tie, for the
            1e-6 and the 1e-9 rectangles (their offsets seen from 100 blocks are ~1e-13).
        rows: first size of the kernel's window buffers; they grow when short (the result
            does not depend on it).

    Returns:
        The per-pair results (``Traced``).

    Shapes:
        targets [T, 2], active [T], group_cells [B]
    """
    if points is None:
        points = GridCsr(np.zeros(width * height, np.int64), np.zeros(width * height, np.int64),
                         np.zeros((0, 2)), np.zeros(0, np.int64))
    n_points = int(points.ids.max(initial=-1)) + 1
    # One signature for the compiled kernel (cached once): C-contiguous float64 / int64 / bool.
    f64 = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
    i64 = lambda a: np.ascontiguousarray(a, dtype=np.int64)  # noqa: E731
    out = kernel.trace(int(width), int(height), f64(targets), np.ascontiguousarray(active, dtype=bool),
                       i64(pieces.start), i64(pieces.count), f64(pieces.data), i64(cells.start), i64(cells.count),
                       f64(cells.data), i64(cells.ids), i64(group_cells), i64(points.start), i64(points.count),
                       f64(points.data), i64(points.ids), n_points, bool(symmetric), float(delta), float(delta9),
                       int(rows))
    return Traced(*out)
