"""The block grid cut up for the block tables (``sim.paths.tables``), as flat numpy arrays.

Which rectangles reach into each free block, each block's free part as a few axis-aligned
cells, and per grid position the obstacle pieces and query points inside it (``GridCsr``
rows for the trace).
"""

from __future__ import annotations

import numpy as np

import sim.paths.geometry as geo
from sim.paths.ragged import GridCsr, expand_ranges


def reaching_rects(squares: np.ndarray, every: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(free block, rectangle) pairs where the rectangle reaches into the block by more than EPS.

    Args:
        squares: each free block's square, in ``BlockGrid``'s numbering.
        every: the rectangles.
        index: ``BlockGrid.index``, the block id of each grid position (-1 where occupied).

    Shapes: squares [B, 4], every [R, 4], index [W, H] -> [m], [m] sorted by block, then rectangle
    """
    width, height = index.shape
    i0 = np.clip(np.floor(every[:, 0]) - 1, 0, width).astype(np.int64)
    i1 = np.clip(np.ceil(every[:, 2]) + 1, 0, width).astype(np.int64)
    j0 = np.clip(np.floor(every[:, 1]) - 1, 0, height).astype(np.int64)
    j1 = np.clip(np.ceil(every[:, 3]) + 1, 0, height).astype(np.int64)
    r, i = expand_ranges(i0, i1 - i0)
    k, j = expand_ranges(j0[r], (j1 - j0)[r])
    r, i = r[k], i[k]
    blk = index[i, j]
    r, blk = r[blk >= 0], blk[blk >= 0]
    sq, ev = squares[blk], every[r]
    ok = ((ev[:, :2] + geo.EPS < sq[:, 2:]) & (ev[:, 2:] - geo.EPS > sq[:, :2])).all(-1)
    r, blk = r[ok], blk[ok]
    order = np.lexsort((r, blk))
    return blk[order], r[order]


def pad_pairs(blk: np.ndarray, rect: np.ndarray, n_blocks: int, values: np.ndarray) -> np.ndarray:
    """Gather ``values[rect]`` per block into rows padded with ``EMPTY_RECT``, in pair order.

    Shapes: blk [m], rect [m] (sorted by block), values [R, 4] -> [B, M, 4]
    """
    count = np.bincount(blk, minlength=n_blocks)
    out = np.tile(np.array(geo.EMPTY_RECT), (n_blocks, max(1, count.max(initial=0)), 1))
    out[blk, np.arange(len(blk)) - (np.cumsum(count) - count)[blk]] = values[rect]
    return out


def free_cells(squares: np.ndarray, every: np.ndarray, blk: np.ndarray,
               rect: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cut each block's free part (square minus the rectangles reaching in) into cells.

    Cuts run along every rectangle edge inside the square; free grid cells in a column are
    merged, which leaves one cell for a plain block and at most a few at corners. A block
    that no rectangle reaches is one cell; the others are done together, padded.

    Shapes: squares [B, 4], every [R, 4], pairs [m] -> cell_block [C], cells [C, 4]
    """
    n_b = len(squares)
    count = np.bincount(blk, minlength=n_b)
    busy = np.flatnonzero(count)
    width = max(1, count.max(initial=0))
    slot = np.arange(len(blk)) - (np.cumsum(count) - count)[blk]
    rects = np.full((n_b, width, 4), np.nan)
    rects[blk, slot] = every[rect]
    rects, sq = rects[busy], squares[busy]

    def cuts(lo, hi, edges):
        inner = np.where((edges > lo[:, None]) & (edges < hi[:, None]), edges, np.inf)
        c = np.sort(np.concatenate([lo[:, None], hi[:, None], inner], axis=1), axis=1)
        c[:, 1:][c[:, 1:] == c[:, :-1]] = np.inf
        return np.sort(c, axis=1)

    xs = cuts(sq[:, 0], sq[:, 2], rects[:, :, [0, 2]].reshape(len(busy), 2 * width))
    ys = cuts(sq[:, 1], sq[:, 3], rects[:, :, [1, 3]].reshape(len(busy), 2 * width))
    mx = (xs[:, :-1] + xs[:, 1:]) / 2
    my = (ys[:, :-1] + ys[:, 1:]) / 2
    px, py, box = mx[:, :, None, None], my[:, None, :, None], rects[:, None, None]
    inside = (px > box[..., 0]) & (px < box[..., 2]) & (py > box[..., 1]) & (py < box[..., 3])
    free = ~inside.any(-1) & np.isfinite(mx)[:, :, None] & np.isfinite(my)[:, None, :]
    prev = np.zeros_like(free)
    prev[:, :, 1:] = free[:, :, :-1]
    nxt = np.zeros_like(free)
    nxt[:, :, :-1] = free[:, :, 1:]
    b, cx, y0 = np.nonzero(free & ~prev)
    _, _, y1 = np.nonzero(free & ~nxt)
    cells = np.stack([xs[b, cx], ys[b, y0], xs[b, cx + 1], ys[b, y1 + 1]], axis=1)
    plain = np.flatnonzero(count == 0)
    cell_block = np.concatenate([plain, busy[b]])
    cells = np.concatenate([squares[plain], cells])
    order = np.argsort(cell_block, kind="stable")
    return cell_block[order], cells[order]


def pieces_per_block(rects: np.ndarray, inner: np.ndarray, width: int, height: int) -> GridCsr:
    """Per grid block, the positive-area parts of ``rects`` in it, each with the part of ``inner``.

    Shapes: rects [R, 4], inner [R, 4] (inside rects) -> rows [N, 8]
    """
    i0 = np.clip(np.floor(rects[:, 0]), 0, width).astype(np.int64)
    i1 = np.clip(np.ceil(rects[:, 2]), 0, width).astype(np.int64)
    j0 = np.clip(np.floor(rects[:, 1]), 0, height).astype(np.int64)
    j1 = np.clip(np.ceil(rects[:, 3]), 0, height).astype(np.int64)
    r, i = expand_ranges(i0, np.maximum(i1 - i0, 0))
    k, j = expand_ranges(j0[r], np.maximum(j1 - j0, 0)[r])
    r, i = r[k], i[k]
    lo, hi = np.stack([i, j], axis=1), np.stack([i + 1, j + 1], axis=1)
    box = np.concatenate([np.maximum(rects[r, :2], lo), np.minimum(rects[r, 2:], hi),
                          np.maximum(inner[r, :2], lo), np.minimum(inner[r, 2:], hi)], axis=1)
    ok = (box[:, 2] > box[:, 0]) & (box[:, 3] > box[:, 1])
    return GridCsr.build(width * height, (i * height + j)[ok], box[ok], r[ok])


def points_per_block(points: np.ndarray, width: int, height: int) -> GridCsr:
    """Per grid block, the points lying in the closed block (a point on an edge is in two)."""
    own, cand = [], []
    for di in (0, 1):
        for dj in (0, 1):
            i = np.floor(points[:, 0]).astype(np.int64) - di
            j = np.floor(points[:, 1]).astype(np.int64) - dj
            x, y = points[:, 0], points[:, 1]
            ok = ((i >= 0) & (i < width) & (j >= 0) & (j < height)
                  & (x >= i) & (x <= i + 1) & (y >= j) & (y <= j + 1))
            own.append(np.flatnonzero(ok))
            cand.append((i * height + j)[ok])
    own, cand = np.concatenate(own), np.concatenate(cand)
    return GridCsr.build(width * height, cand, points[own], own)
