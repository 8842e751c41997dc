"""Pure, batched geometry kernels for disc agents among axis-aligned rectangles.

Every function works on numpy arrays and on torch tensors alike (the array module is taken
from the first argument) and broadcasts over leading dimensions, so the same kernel serves
the one-off precompute (numpy) and the per-step hot path (torch float64).

Conventions (DESIGN §2, §4): world units are blocks, origin bottom-left. A rectangle is a
row ``(x0, y0, x1, y1)`` with ``x0 < x1`` and ``y0 < y1``. An agent of radius ``r`` is kept
out of the *configuration-space obstacles*: every rectangle inflated by ``r`` on each side
with square corners, plus the map boundary shrunk by ``r``. A point on an inflated edge is
free and a segment along an inflated edge is clear; to make grazing robust to rounding,
interiors are tested against rectangles shrunk by a tolerance ``eps``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

EPS = 1e-9
"""Default tolerance: a rectangle's interior is tested shrunk by this much on every side."""

EMPTY_RECT = (-10.0, -10.0, -10.0, -10.0)
"""A zero-area rectangle, used to pad candidate lists: no segment or point ever hits it."""


def _xp(a: Any):
    return torch if isinstance(a, torch.Tensor) else np


def inflate(rects, radius: float):
    """Inflate rectangles by ``radius`` on every side (square corners).

    A negative ``radius`` shrinks them, which is how the tolerance ``eps`` is applied.

    Args:
        rects: rectangles ``(x0, y0, x1, y1)``.
        radius: distance to push every edge outwards.

    Returns:
        The inflated rectangles, same type as ``rects``.

    Shapes:
        rects [..., 4] -> [..., 4]
    """
    xp = _xp(rects)
    if xp is torch:
        offset = torch.tensor([-radius, -radius, radius, radius], dtype=rects.dtype, device=rects.device)
    else:
        offset = np.array([-radius, -radius, radius, radius], dtype=np.float64)
    return rects + offset


def segment_hits_rect(p, q, rects, eps: float = EPS):
    """Whether the closed segment ``p -> q`` meets the open interior of each rectangle.

    Liang–Barsky clipping: on each axis the segment ``p + t (q - p)`` lies strictly inside
    the slab ``(lo, hi)`` for ``t`` in an open interval; it hits the rectangle when the
    intersection of both intervals with ``[0, 1]`` has positive length. A zero component of
    ``q - p`` makes ``1 / d`` infinite; ``fmin``/``fmax`` drop the NaN that ``0 * inf`` gives
    when the segment runs exactly along a slab edge, which correctly counts as outside.
    Rectangles are shrunk by ``eps`` first, so a segment that grazes an edge or a corner
    (within ``eps``) is clear. Zero-area rectangles (``EMPTY_RECT``) are never hit.

    Args:
        p: segment starts.
        q: segment ends.
        rects: rectangles ``(x0, y0, x1, y1)``.
        eps: tolerance; pass 0 for rectangles that are already shrunk.

    Returns:
        Boolean array, True where the segment enters the rectangle's interior.

    Shapes:
        p [..., 2], q [..., 2], rects [..., 4] (broadcast together) -> [...]
    """
    xp = _xp(p)
    if eps:
        rects = inflate(rects, -eps)
    lo, hi = rects[..., :2], rects[..., 2:]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / (q - p)
        t1 = (lo - p) * inv
        t2 = (hi - p) * inv
    t_in = xp.amax(xp.fmin(t1, t2), -1)
    t_out = xp.amin(xp.fmax(t1, t2), -1)
    return (t_in < t_out) & (t_in < 1.0) & (t_out > 0.0)


def cone_hits_rect(boxes, apex, rects):
    """Whether the convex hull of an axis-aligned box and a point meets a closed rectangle.

    Every segment from a point of the box to the apex lies in that hull, so a rectangle the
    hull misses can never block such a segment. Exact separating-axis test: the hull's edges
    are box edges (axis-aligned) or lie on apex-to-corner lines, so the axes x, y and the
    normals of the four apex-to-corner lines decide. Touching counts as meeting; pass
    rectangles shrunk by the tolerance to let grazing through.

    Args:
        boxes: axis-aligned boxes ``(x0, y0, x1, y1)``.
        apex: points.
        rects: rectangles ``(x0, y0, x1, y1)``.

    Returns:
        Boolean array, True where hull and rectangle share a point.

    Shapes:
        boxes [..., 4], apex [..., 2], rects [..., 4] (broadcast together) -> [...]
    """
    xp = _xp(boxes)
    ax, ay = apex[..., 0], apex[..., 1]
    x0, y0, x1, y1 = (boxes[..., k] for k in range(4))
    rx0, ry0, rx1, ry1 = (rects[..., k] for k in range(4))
    meets = ((xp.minimum(x0, ax) <= rx1) & (rx0 <= xp.maximum(x1, ax))
             & (xp.minimum(y0, ay) <= ry1) & (ry0 <= xp.maximum(y1, ay)))
    # Corners relative to the apex: a=(l, b), b=(l, t), c=(r, b), d=(r, t).
    l, r, b, t = x0 - ax, x1 - ax, y0 - ay, y1 - ay
    w, h = r - l, t - b
    ab, ac, ad = l * h, -b * w, l * t - b * r
    bc, bd, cd = l * b - t * r, -t * w, r * h
    cx, cy = (rx0 + rx1) / 2 - ax, (ry0 + ry1) / 2 - ay
    hx, hy = (rx1 - rx0) / 2, (ry1 - ry0) / 2
    zero = xp.zeros_like(ab)
    # Axis k is normal to the line apex -> corner k; projections are cross(corner_k, p).
    axes = (
        (l, b, (zero, ab, ac, ad)),
        (l, t, (-ab, zero, bc, bd)),
        (r, b, (-ac, -bc, zero, cd)),
        (r, t, (-ad, -bd, -cd, zero)),
    )
    apart = xp.zeros_like(meets)
    for kx, ky, proj in axes:
        lo = xp.minimum(xp.minimum(proj[0], proj[1]), xp.minimum(proj[2], proj[3]))
        hi = xp.maximum(xp.maximum(proj[0], proj[1]), xp.maximum(proj[2], proj[3]))
        centre = kx * cy - ky * cx
        extent = xp.abs(ky) * hx + xp.abs(kx) * hy
        apart = apart | (hi < centre - extent) | (centre + extent < lo)
    return meets & ~apart


def point_in_rect(points, rects, eps: float = EPS):
    """Whether each point lies strictly inside a rectangle shrunk by ``eps``.

    Args:
        points: query points.
        rects: rectangles ``(x0, y0, x1, y1)``.
        eps: tolerance; points within ``eps`` of an edge count as outside.

    Returns:
        Boolean array.

    Shapes:
        points [..., 2], rects [..., 4] (broadcast together) -> [...]
    """
    inside = (points > rects[..., :2] + eps) & (points < rects[..., 2:] - eps)
    return inside[..., 0] & inside[..., 1]


def wall_rects(width: int, height: int, thickness: float = 1.0) -> np.ndarray:
    """The map boundary as four rectangles just outside the map.

    Inflating them by the radius together with the obstacles turns "inside the shrunk map"
    into one more "not inside any inflated rectangle" test.

    Args:
        width: map width in blocks.
        height: map height in blocks.
        thickness: how far the walls reach outside the map.

    Returns:
        Four rectangles: left, right, bottom, top.

    Shapes:
        -> [4, 4]
    """
    t = thickness
    return np.array(
        [
            [-t, -t, 0.0, height + t],
            [width, -t, width + t, height + t],
            [-t, -t, width + t, 0.0],
            [-t, height, width + t, height + t],
        ],
        dtype=np.float64,
    )


def seams(rects, width: int, height: int, radius: float) -> np.ndarray:
    """Rectangles that close zero-width gaps between touching configuration-space rectangles.

    Two closed rectangles that share an edge of positive length (or one flush with the
    shrunk map boundary) leave that edge outside both open interiors, yet no disc fits
    through. A thin rectangle straddling the shared edge, inside the union of the two,
    closes it; corners that only touch at a point stay passable.

    Args:
        rects: inflated obstacles.
        width: map width.
        height: map height.
        radius: agent radius (places the walls).

    Returns:
        The seam rectangles.

    Shapes:
        rects [R, 4] -> [S, 4]
    """
    every = np.concatenate([np.asarray(rects, dtype=np.float64).reshape(-1, 4),
                            inflate(wall_rects(width, height), radius)])
    out = []
    for axis in (0, 1):
        lo, hi, other = every[:, axis], every[:, axis + 2], 1 - axis
        a, b = np.nonzero(np.abs(hi[:, None] - lo[None, :]) <= 1e-12)
        start = np.maximum(every[a, other], every[b, other])
        stop = np.minimum(every[a, other + 2], every[b, other + 2])
        a, b, start, stop = (v[stop - start > 1e-12] for v in (a, b, start, stop))
        half = 0.5 * np.minimum(hi[a] - lo[a], hi[b] - lo[b])
        edge = hi[a]
        seam = np.empty((len(a), 4))
        seam[:, axis], seam[:, axis + 2] = edge - half, edge + half
        seam[:, other], seam[:, other + 2] = start, stop
        out.append(seam)
    return np.concatenate(out)


def config_rects(obstacles: np.ndarray, width: int, height: int, radius: float) -> np.ndarray:
    """The configuration-space rectangles: obstacles inflated by ``radius``, plus ``seams``.

    Shapes: obstacles [R, 4] -> [R + S, 4]
    """
    rects = inflate(np.asarray(obstacles, dtype=np.float64).reshape(-1, 4), radius)
    return np.concatenate([rects, seams(rects, width, height, radius)])


def points_free(points, rects, width: int, height: int, radius: float, eps: float = EPS):
    """Whether points lie in free configuration space.

    Free = inside ``[r, W - r] x [r, H - r]`` and not strictly inside any
    configuration-space rectangle (both with tolerance ``eps``, so contact counts as free).

    Args:
        points: query points.
        rects: configuration-space rectangles (``config_rects``).
        width: map width.
        height: map height.
        radius: agent radius ``r``.
        eps: tolerance.

    Returns:
        Boolean array.

    Shapes:
        points [..., 2], rects [R, 4] -> [...]
    """
    lo = radius - eps
    inside_map = (
        (points[..., 0] >= lo)
        & (points[..., 0] <= width - lo)
        & (points[..., 1] >= lo)
        & (points[..., 1] <= height - lo)
    )
    if len(rects) == 0:
        return inside_map
    return inside_map & ~point_in_rect(points[..., None, :], rects, eps).any(-1)


def visible(p, q, rects, eps: float = EPS):
    """Whether segments are clear of every rectangle (dense test, for small batches).

    Args:
        p: segment starts.
        q: segment ends.
        rects: configuration-space rectangles (already inflated).
        eps: tolerance.

    Returns:
        Boolean array, True where no rectangle interior is entered.

    Shapes:
        p [..., 2], q [..., 2], rects [R, 4] -> [...]
    """
    if len(rects) == 0:
        xp = _xp(p)
        shape = xp.broadcast_shapes(p.shape, q.shape)[:-1]
        return xp.ones(shape, dtype=bool) if xp is np else torch.ones(shape, dtype=torch.bool)
    hit = segment_hits_rect(p[..., None, :], q[..., None, :], rects, eps)
    return ~(hit.any(-1) if _xp(p) is np else hit.any(dim=-1))


def mutual_visibility(points: np.ndarray, rects: np.ndarray, eps: float = EPS,
                      near: int = 8, chunk: int = 1 << 21) -> np.ndarray:
    """All-pairs ``visible(points[:, None], points[None], rects)``, bit for bit, but pruned.

    The relation is symmetric, so only pairs ``i < j`` are tested. Each pair is first
    clipped against the ``near`` rectangles closest to either end (most blocked segments
    are blocked there); the survivors are tested only against the rectangles whose box
    overlaps the segment's box, the only ones ``segment_hits_rect`` can report. Every test
    is the same kernel on the same operands, so the answer equals the dense one exactly.

    Shapes: points [V, 2] (numpy), rects [R, 4] -> [V, V]
    """
    n = len(points)
    vis = np.ones((n, n), dtype=bool)
    if n == 0 or len(rects) == 0:
        return vis
    i, j = np.triu_indices(n, 1)
    gap = np.maximum(np.maximum(rects[None, :, :2] - points[:, None], points[:, None] - rects[None, :, 2:]), 0.0)
    nearest = np.argsort((gap ** 2).sum(-1), axis=1, kind="stable")[:, :near]
    alive = np.ones(len(i), dtype=bool)
    for k in range(nearest.shape[1]):
        for end in (i, j):
            a = np.flatnonzero(alive)
            hit = segment_hits_rect(points[i[a]], points[j[a]], rects[nearest[end[a], k]], eps)
            alive[a[hit]] = False
    a = np.flatnonzero(alive)
    step = max(1, chunk // len(rects))
    for s in range(0, len(a), step):
        b = a[s:s + step]
        p, q = points[i[b]], points[j[b]]
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        # A hit needs the segment inside the shrunk rectangle somewhere: boxes must overlap.
        c, r = np.nonzero((lo[:, None] < rects[None, :, 2:]).all(-1) & (rects[None, :, :2] < hi[:, None]).all(-1))
        blocked = np.zeros(len(b), dtype=bool)
        blocked[c[segment_hits_rect(p[c], q[c], rects[r], eps)]] = True
        alive[b] = ~blocked
    vis[i, j] = alive
    vis[j, i] = alive
    vis[np.arange(n), np.arange(n)] = visible(points, points, rects, eps)
    return vis
