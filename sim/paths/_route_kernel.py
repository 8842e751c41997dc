"""The per-step shortest-path query of ``sim.paths.tables.BlockVisibility``: ``SD`` and waypoint per point.

``route`` is one loop over the query points: find the point's free block, test it against the
rectangles reaching into that block, then walk its block row of candidate entries (the goal or
a vertex, each with ``D_g``), clip the segment point → entry against the entry's few rectangles
and keep the best cost and the first waypoint reaching it. ``toward`` turns that into ``SP``.
The arithmetic is that of the torch code they replaced, operation for operation, so the results
are the same bits:

- a distance is ``torch.linalg.vector_norm`` of the 2-vector ``(dx, dy)``, which torch's CPU
  kernel accumulates as ``sqrt(fma(dy, dy, dx * dx))`` (one rounding in the sum; a plain
  ``sqrt(dx * dx + dy * dy)`` or ``hypot`` differ in the last bit on ~8% of random vectors;
  ``tests/sim/paths/test_tables.py`` compares the two bit for bit);
- the segment test is ``sim.paths.geometry.segment_hits_rect`` with ``eps=0`` on rectangles that
  are already shrunk, with IEEE division (``1 / 0 = inf``), hence ``error_model="numpy"``;
- the free-space test is ``sim.paths.geometry.points_free``.

The helpers (``_fma``, ``_norm``, ``_hits``, ``_free``) stay in this file: numba's cache
(``cache=True``) notices changes to the cached function's own file only, so a compiled callee
in another file could go stale in the cache.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``: the FMA instruction or libm's ``fma``)."""
    if not all(isinstance(v, types.Float) for v in (a, b, c)):
        return None
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@numba.njit(cache=True, error_model="numpy")
def _norm(dx: float, dy: float) -> float:
    """``torch.linalg.vector_norm`` of ``(dx, dy)``, bit for bit (see the module docstring)."""
    return math.sqrt(_fma(dy, dy, dx * dx))


@numba.njit(cache=True, error_model="numpy")
def _hits(px: float, py: float, qx: float, qy: float, x0: float, y0: float, x1: float, y1: float) -> bool:
    """``segment_hits_rect(p, q, (x0, y0, x1, y1), eps=0)`` for one segment and one rectangle.

    Scalars, not a row view of the table: a view costs a reference count update per call.

    ``fmin``/``fmax`` drop the NaN of ``0 * inf`` (a segment along a slab edge) as numpy's do;
    an axis where both ends are NaN makes torch's ``amax``/``amin`` NaN, hence no hit.
    """
    ix = 1.0 / (qx - px)
    iy = 1.0 / (qy - py)
    ax, bx = (x0 - px) * ix, (x1 - px) * ix
    ay, by = (y0 - py) * iy, (y1 - py) * iy
    if (ax != ax and bx != bx) or (ay != ay and by != by):
        return False
    x_in, x_out = (bx, bx) if ax != ax else (ax, ax) if bx != bx else (min(ax, bx), max(ax, bx))
    y_in, y_out = (by, by) if ay != ay else (ay, ay) if by != by else (min(ay, by), max(ay, by))
    t_in, t_out = max(x_in, y_in), min(x_out, y_out)
    return t_in < t_out and t_in < 1.0 and t_out > 0.0


@numba.njit(cache=True, error_model="numpy")
def _free(px: float, py: float, width: int, height: int, radius: float, rects: np.ndarray,
          eps: float) -> bool:
    """``sim.paths.geometry.points_free`` of one point: inside the shrunk map, in no rectangle's interior."""
    lo = radius - eps
    if not (px >= lo and px <= width - lo and py >= lo and py <= height - lo):  # NaN fails too
        return False
    for k in range(rects.shape[0]):
        if (px > rects[k, 0] + eps and py > rects[k, 1] + eps
                and px < rects[k, 2] - eps and py < rects[k, 3] - eps):
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def route(x: np.ndarray, gid: np.ndarray, width: int, height: int, radius: float, rects: np.ndarray,
          eps: float, block_index: np.ndarray, block_rects: np.ndarray, row_start: np.ndarray,
          row_length: np.ndarray, entry_xy: np.ndarray, entry_base: np.ndarray, test_start: np.ndarray,
          tests: np.ndarray, test_rect: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``SD`` and the next waypoint of each point from its block row (``BlockVisibility.pack``).

    Args:
        x: query points.
        gid: goal id of each point; row ``gid * B + b`` holds block ``b``'s entries for it.
        width, height: map size in blocks.
        radius, rects, eps: the agent radius and the configuration-space rectangles, for
            ``points_free`` of the points off the free blocks.
        block_index: the free block of each grid position ``i * height + j`` (``BlockGrid.index``
            flattened; -1 where occupied).
        block_rects: per block, the rectangles reaching into it, shrunk by EPS, padded with
            ``EMPTY_RECT``.
        row_start, row_length: each row's range of entries.
        entry_xy, entry_base: each entry's position and distance to the goal.
        test_start, tests: each entry's range of rectangle tests.
        test_rect: the rectangles to clip against, already shrunk by EPS.

    Returns:
        ``(sd, waypoint)``. Off the free blocks ``sd`` is inf where the point is not free and
        NaN where it is (left to the exact fallback); on them it is inf inside a rectangle or
        when no entry is visible. The waypoint is the first entry reaching the best cost among
        those not at the point itself (the first entry of the row if none does); it is the
        point itself where ``sd`` is 0, inf or NaN.

    Shapes:
        x [N, 2], gid [N], rects [R, 4], block_index [W * H], block_rects [B, M, 4],
        row_start, row_length [G * B], entry_xy [E, 2], entry_base, test_start, tests [E],
        test_rect [F, 4] -> [N], [N, 2]
    """
    n, n_blocks = x.shape[0], block_rects.shape[0]
    sd = np.empty(n)
    wp = x.copy()
    for i in range(n):
        px, py = x[i, 0], x[i, 1]
        fx, fy = np.floor(px), np.floor(py)
        inside = fx >= 0 and fx < width and fy >= 0 and fy < height  # NaN fails too
        b = block_index[int(fx) * height + int(fy)] if inside else -1
        if b < 0:
            # Off the free blocks: dead agents' slots sit here every step, and nearly all such
            # points are inside an obstacle, where the exact answer is (inf, x) for any target.
            sd[i] = np.nan if _free(px, py, width, height, radius, rects, eps) else np.inf
            continue
        free = True
        for k in range(block_rects.shape[1]):
            if (px > block_rects[b, k, 0] and py > block_rects[b, k, 1]
                    and px < block_rects[b, k, 2] and py < block_rects[b, k, 3]):
                free = False
                break
        if not free:
            sd[i] = np.inf
            continue
        best_sd, best, win = np.inf, np.inf, -1
        start = row_start[gid[i] * n_blocks + b]
        stop = start + row_length[gid[i] * n_blocks + b]
        for e in range(start, stop):
            qx, qy = entry_xy[e, 0], entry_xy[e, 1]
            blocked = False
            for f in range(test_start[e], test_start[e] + tests[e]):
                if _hits(px, py, qx, qy, test_rect[f, 0], test_rect[f, 1], test_rect[f, 2], test_rect[f, 3]):
                    blocked = True
                    break
            if blocked:
                continue
            dist = _norm(qx - px, qy - py)
            cost = dist + entry_base[e]
            best_sd = min(best_sd, cost)
            # Strictly better only, so ties keep the first entry; entries at x are skipped.
            if dist > 0 and cost < best:
                best, win = cost, e
        if win < 0 and stop > start:
            win = start  # no pick is finite: the first entry ties with all (as argmin of infs)
        sd[i] = best_sd
        if best_sd > 0 and best_sd < np.inf and win >= 0:
            wp[i, 0], wp[i, 1] = entry_xy[win, 0], entry_xy[win, 1]
    return sd, wp


@numba.njit(cache=True, error_model="numpy")
def toward(x: np.ndarray, sd: np.ndarray, wp: np.ndarray, v_max: float) -> np.ndarray:
    """``SP`` from ``route``'s output: toward the waypoint at speed ``min(v_max, sd)``.

    Zero where ``sd`` is inf or the waypoint is the point itself. The torch expression it
    replaces, operation for operation:
    ``where(|d| > 0, d / clamp(|d|, min=1e-300) * where(isfinite(sd), min(sd, v_max), 0), 0)``
    with ``d = wp - x``.

    Shapes: x [N, 2], sd [N], wp [N, 2] -> [N, 2]
    """
    out = np.zeros_like(x)
    for i in range(x.shape[0]):
        dx, dy = wp[i, 0] - x[i, 0], wp[i, 1] - x[i, 1]
        norm = _norm(dx, dy)
        if not norm > 0:  # NaN too
            continue
        speed = min(sd[i], v_max) if math.isfinite(sd[i]) else 0.0
        norm = max(norm, 1e-300)
        out[i, 0], out[i, 1] = dx / norm * speed, dy / norm * speed
    return out
