"""Pure batched kernels for the crowd navigator: closed-form distances along straight motions,
the anticipatory time-to-collision energy gradient (Karamouzas et al. 2017) and the uniform
grid neighbour search, and the small helpers of compact neighbour lists.

Vectors are passed as separate x and y component tensors (structure of arrays): reductions
over a trailing axis of size 2 dominate the runtime on CPU otherwise. Every function
broadcasts over its inputs and works on float64. A "motion" is the straight segment
``a + γ d`` for ``γ ∈ [0, 1]``; a rectangle is ``(x0, y0, x1, y1)``. These kernels know
nothing about maps or the navigator's stages; ``sim/crowd.py`` composes them.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

Tensor = torch.Tensor

# Guards divisions by squared lengths. It is far below any length that matters, so a
# zero-length motion yields γ = 0 exactly instead of 0/0.
TINY = 1e-300

# Time-to-collision kernel guards: the floor of the discriminant and the largest τ/τ0 that
# still counts as a hit (both explained where they are used).
_DISC_FLOOR = 1e-300
_Q_FAR = 600.0

# Squared distance that stands for "not a partner" (self, padding): finite, so that products
# with zero stay zero, and far beyond any cutoff.
FAR2 = 1e30


def pair_min_distance(px: Tensor, py: Tensor, dx: Tensor, dy: Tensor) -> Tensor:
    """Minimum of ``|p + γ d|`` over ``γ ∈ [0, 1]`` (closed form of the quadratic).

    Two discs moving on straight lines stay apart along the whole step iff this distance of
    their relative motion is at least the sum of their radii.

    Args:
        px, py: relative start position ``p_i − p_j``.
        dx, dy: relative displacement ``d_i − d_j``.

    Returns:
        The minimum distance; equal to ``hypot(px, py)`` bit for bit when ``d`` is zero.

    Shapes:
        all [...] (broadcast) -> [...]
    """
    gamma = (-(px * dx + py * dy) / (dx * dx + dy * dy + TINY)).clamp(0.0, 1.0)
    cx, cy = px + gamma * dx, py + gamma * dy
    return (cx * cx + cy * cy).sqrt()


def point_rect_offset(qx: Tensor, qy: Tensor, rect: tuple[Tensor, ...]) -> tuple[Tensor, Tensor]:
    """Offset of points from their closest point on solid rectangles (zero inside).

    The half-plane through the closest point, normal to this offset, separates the point from
    the (convex) rectangle; the navigator's linearised obstacle constraint relies on it.

    Args:
        qx, qy: points.
        rect: ``(x0, y0, x1, y1)``.

    Shapes:
        all [...] (broadcast) -> [...], [...]
    """
    x0, y0, x1, y1 = rect
    return qx - torch.minimum(torch.maximum(qx, x0), x1), qy - torch.minimum(torch.maximum(qy, y0), y1)


def point_rect_distance(qx: Tensor, qy: Tensor, rect: tuple[Tensor, ...]) -> Tensor:
    """Distance from points to solid rectangles (0 inside). Shapes: all [...] -> [...]."""
    ox, oy = point_rect_offset(qx, qy, rect)
    return (ox * ox + oy * oy).sqrt()


def segment_rect_linf_distance(ax: Tensor, ay: Tensor, dx: Tensor, dy: Tensor,
                               rect: tuple[Tensor, ...]) -> Tensor:
    """Exact Chebyshev (L∞) distance between segments ``a + γ d`` and solid rectangles.

    Agents keep an L∞ clearance ``r`` from obstacles: their configuration-space obstacles are
    the rectangles inflated by ``r`` with square corners, exactly the ones the shortest-path
    planner routes around (``sim.paths``), so every spot the navigator allows has a finite
    ``SD``. Along the segment, ``max(gap_x(γ), gap_y(γ))`` is convex and piecewise linear; its
    minimum lies at an end, a kink of one gap (the segment crossing a side's line) or where two
    linear pieces of the gaps cross. All ten candidates are evaluated and the least is taken.

    Shapes:
        all [...] (broadcast) -> [...]
    """
    x0, y0, x1, y1 = rect
    big = torch.finfo(torch.float64).max

    def ratio(num: Tensor, den: Tensor) -> Tensor:
        ok = den != 0
        return torch.where(ok, num / torch.where(ok, den, 1.0), 0.0)

    candidates = [
        torch.zeros_like(ax + x0), torch.ones_like(ax + x0),
        ratio(x0 - ax, dx), ratio(x1 - ax, dx), ratio(y0 - ay, dy), ratio(y1 - ay, dy),
        ratio((x0 - ax) - (y0 - ay), dx - dy), ratio((x0 - ax) + (y1 - ay), dx + dy),
        ratio((x1 - ax) + (y0 - ay), dx + dy), ratio((x1 - ax) - (y1 - ay), dx - dy),
    ]
    gamma = torch.stack(torch.broadcast_tensors(*candidates), -1).clamp(0.0, 1.0)
    qx = ax.unsqueeze(-1) + gamma * dx.unsqueeze(-1)
    qy = ay.unsqueeze(-1) + gamma * dy.unsqueeze(-1)
    gx = torch.maximum(torch.maximum(x0.unsqueeze(-1) - qx, qx - x1.unsqueeze(-1)), torch.zeros_like(qx))
    gy = torch.maximum(torch.maximum(y0.unsqueeze(-1) - qy, qy - y1.unsqueeze(-1)), torch.zeros_like(qy))
    return torch.maximum(gx, gy).nan_to_num(big).amin(-1)


def segment_rect_distance(ax: Tensor, ay: Tensor, dx: Tensor, dy: Tensor,
                          rect: tuple[Tensor, ...]) -> Tensor:
    """Exact distance between segments ``a + γ d`` and solid rectangles.

    For disjoint convex sets the minimum is attained between a vertex of one and the other
    set: the least of the two endpoint-to-rectangle and four corner-to-segment distances. A
    slab test sets it to 0 when the segment crosses the rectangle.

    Args:
        ax, ay: segment starts.
        dx, dy: segment displacements.
        rect: ``(x0, y0, x1, y1)``.

    Returns:
        Distances; equal to ``point_rect_distance(a, rect)`` bit for bit when ``d`` is zero
        and ``a`` is outside the rectangle.

    Shapes:
        all [...] (broadcast) -> [...]
    """
    x0, y0, x1, y1 = rect
    ends = torch.minimum(point_rect_distance(ax, ay, rect), point_rect_distance(ax + dx, ay + dy, rect))
    # Corners on a new trailing axis: [..., 4].
    cx = torch.stack((x0, x1, x0, x1), -1)
    cy = torch.stack((y0, y0, y1, y1), -1)
    corner = pair_min_distance(ax.unsqueeze(-1) - cx, ay.unsqueeze(-1) - cy,
                               dx.unsqueeze(-1), dy.unsqueeze(-1)).amin(-1)
    dist = torch.minimum(ends, corner)
    # Slab test: the parameter interval inside each axis' slab; with a zero component the
    # whole line is inside that slab or outside it.
    t_in = torch.zeros_like(dist)
    t_out = torch.ones_like(dist)
    for a, d, lo, hi in ((ax, dx, x0, x1), (ay, dy, y0, y1)):
        moving = d != 0
        safe = torch.where(moving, d, 1.0)
        t_lo, t_hi = (lo - a) / safe, (hi - a) / safe
        inside = (a >= lo) & (a <= hi)
        t_in = torch.maximum(t_in, torch.where(moving, torch.minimum(t_lo, t_hi), torch.where(inside, 0.0, 2.0)))
        t_out = torch.minimum(t_out, torch.where(moving, torch.maximum(t_lo, t_hi), torch.where(inside, 1.0, -1.0)))
    return torch.where(t_in <= t_out, 0.0, dist)


def ttc_energy_gradient(px: Tensor, py: Tensor, ux: Tensor, uy: Tensor, radius_sum: float,
                        k: float, tau0: float, p: float, tau_min: float,
                        disc_min: float, weight: Tensor | None = None,
                        dist2: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """Gradient of the time-to-collision energy ``k τ^{-p} e^{-τ/τ0}`` w.r.t. ``u_i``.

    ``τ`` is the first time at which discs at relative position ``p`` moving with relative
    velocity ``u`` touch (Karamouzas et al. 2014, 2017); pairs that never touch contribute 0.
    With ``disc = b² − a c`` (``a = |u|²``, ``b = p·u``, ``c = |p|² − R²``),
    ``∂τ/∂u_i = τ (p + τ u) / sqrt(disc)``: descending the energy pushes ``u_i`` along the
    relative position at the moment of contact.

    Args:
        px, py: ``p_i − p_j``.
        ux, uy: ``u_i − u_j`` (velocities in the energy's time unit).
        radius_sum: ``R``, the contact distance.
        k, tau0, p: energy parameters.
        tau_min: lower clamp of ``τ`` (the energy is singular at contact, which the hard
            constraints handle).
        disc_min: lower clamp of ``sqrt(disc)`` (grazing encounters are singular too).
        weight: optional pair mask; pairs where it is False contribute exactly 0.
        dist2: ``|p|²`` when the caller already has it (saves recomputing it every call).

    Returns:
        ``∂E_ij/∂u_i`` as ``(gx, gy)``; the gradient w.r.t. ``u_j`` is its negative.

    Shapes:
        all [...] (broadcast) -> [...], [...]
    """
    a = torch.addcmul(ux * ux, uy, uy)
    b = torch.addcmul(px * ux, py, uy)
    c = (torch.addcmul(px * px, py, py) if dist2 is None else dist2) - radius_sum * radius_sum
    disc = torch.addcmul(b * b, a, c, value=-1.0)
    # The floor on disc (not 0) and the cap on τ keep every entry, hit or not, away from the
    # CPU's slow paths (sqrt of 0, exp underflowing to subnormals), which cost far more than
    # the arithmetic; neither changes a pair that contributes anything representable.
    root = disc.clamp_min(_DISC_FLOOR).sqrt()
    # c / (root − b) is the stable form of (−b − root) / a.
    tau_far = _Q_FAR * tau0
    tau = (c.clamp_min(0.0) / (root - b).clamp_min(TINY)).clamp(tau_min, tau_far)
    # A pair farther than tau_far from contact is a miss: e^{-τ/τ0} < e^{-600} is below any
    # sum it could join.
    hit = (b < 0) & (disc > 0) & (tau < tau_far)
    if weight is not None:
        hit &= weight
    # k τ^{-p} e^{-τ/τ0} (p/τ + 1/τ0) τ = k e^{-τ/τ0} (p + τ/τ0) τ^{-p}; misses are zeroed by a
    # 0/1 factor, several times cheaper than ``where`` on CPU.
    q = tau / tau0
    scale = (q.neg().exp() * (q + p) * tau.pow(-p)) / root.clamp_min(disc_min) * (hit.to(tau.dtype) * -k)
    return scale * torch.addcmul(px, tau, ux), scale * torch.addcmul(py, tau, uy)


def neighbour_candidates(px: torch.Tensor, py: torch.Tensor, alive: torch.Tensor, cell: float,
                         grid_shape: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
    """Candidate neighbours from the 3×3 cells around each agent's cell of a uniform grid.

    Returns:
        ``(slot, mask)``: slot indices ``j`` (within the same environment) of candidates, and
        which are alive others. Every pair closer than ``cell`` is among the candidates.

    Shapes:
        px, py, alive: [E, N] -> [E, N, K], [E, N, K]
    """
    e, n = alive.shape
    device = alive.device
    env = torch.arange(e, device=device).unsqueeze(1)
    own = torch.arange(n, device=device).expand(e, n).unsqueeze(-1)  # [E, N, 1]
    gx, gy = grid_shape
    cx = (px / cell).floor().long().clamp(0, gx - 1)
    cy = (py / cell).floor().long().clamp(0, gy - 1)
    sentinel = e * gx * gy  # dead slots live in one extra cell that nobody looks at
    cell_id = torch.where(alive, env * gx * gy + cx * gy + cy, sentinel).reshape(-1)
    order = torch.argsort(cell_id, stable=True)
    counts = torch.bincount(cell_id, minlength=sentinel + 1)
    starts = counts.cumsum(0) - counts
    capacity = max(int(counts[:sentinel].max()), 1)
    offs = torch.tensor([-1, 0, 1], device=device)
    nx = cx.unsqueeze(-1) + offs.repeat_interleave(3)  # [E, N, 9]
    ny = cy.unsqueeze(-1) + offs.repeat(3)
    inside = (nx >= 0) & (nx < gx) & (ny >= 0) & (ny < gy)
    nb_cell = torch.where(inside, env.unsqueeze(-1) * gx * gy + nx * gy + ny, sentinel)
    slot = torch.arange(capacity, device=device)
    pos = (starts[nb_cell].unsqueeze(-1) + slot).clamp_max(e * n - 1)  # [E, N, 9, C]
    valid = (slot < counts[nb_cell].unsqueeze(-1)).reshape(e, n, -1)
    # A cell holds one environment's agents only, so flat index mod N is the slot.
    local = (order[pos] % max(n, 1)).reshape(e, n, -1)
    mask = valid & (local != own) & alive.unsqueeze(-1)
    return torch.where(mask, local, own), mask


@dataclass
class Pairs:
    """A compact neighbour list: the partners ``j`` of every agent ``i`` within the neighbour
    cutoff, in ascending slot order, padded to the largest count in the batch.

    Padding has ``d2 = FAR2`` (so it is never within any radius and its normal is ~0); its
    ``dp`` is finite and ``valid`` is False. Whatever ``K`` the batch needs, an environment's real entries are the
    same and in the same order.

    Shapes:
        slot, valid, dpx, dpy, d2, dist: [E, N, K] (``dp = p_i − p_j``, ``d2 = |dp|²``)
    """

    slot: Tensor
    valid: Tensor
    dpx: Tensor
    dpy: Tensor
    d2: Tensor
    dist: Tensor

    def take(self, x: Tensor) -> Tensor:
        """A per-agent quantity at every partner. Shapes: [E, N] -> [E, N, K]."""
        return take_rows(x, self.slot)


def neighbour_pairs(px: Tensor, py: Tensor, alive: Tensor, cutoff: float, dense: bool,
                    grid_shape: tuple[int, int]) -> Pairs:
    """Every pair of alive agents closer than ``cutoff``, as compact per-agent lists.

    Dense: every slot is a candidate, with no mask, so dead slots must be placed farther than
    ``cutoff`` from everyone; with tens of agents the [E, N, N] block is cheaper than any
    search. Otherwise candidates come from the uniform grid (``neighbour_candidates``).

    Shapes:
        px, py, alive: [E, N] -> Pairs of [E, N, K]
    """
    e, n = alive.shape
    if dense:
        dpx, dpy = px.unsqueeze(2) - px.unsqueeze(1), py.unsqueeze(2) - py.unsqueeze(1)
        d2 = dpx * dpx + dpy * dpy
        # An agent is not its own partner; padding points at itself and so reads as a
        # partner far away.
        d2.diagonal(dim1=1, dim2=2).fill_(FAR2)
        order, valid = compact(d2 < cutoff * cutoff, torch.arange(n, device=px.device).unsqueeze(1))
        slot, pick = order, d2.gather(2, order)
    else:
        cand, mask = neighbour_candidates(px, py, alive, cutoff, grid_shape)
        dpx, dpy = px.unsqueeze(2) - take_rows(px, cand), py.unsqueeze(2) - take_rows(py, cand)
        d2 = dpx * dpx + dpy * dpy
        order, valid = compact(mask & (d2 < cutoff * cutoff), 0)
        slot, pick = cand.gather(2, order), torch.where(valid, d2.gather(2, order), FAR2)
    return Pairs(slot, valid, dpx.gather(2, order), dpy.gather(2, order), pick, pick.sqrt())


def take_rows(x: Tensor, slot: Tensor) -> Tensor:
    """``x[e, slot[e, i, k]]``. Shapes: x [E, N], slot [E, N, K] -> [E, N, K]."""
    e, n, k = slot.shape
    return x.gather(1, slot.reshape(e, n * k)).view(e, n, k)


def compact(keep: Tensor, fill: Tensor | int) -> tuple[Tensor, Tensor]:
    """Indices of the True entries of every row, in ascending order, padded with ``fill`` to
    the largest count (one synchronisation).

    A running count gives each kept entry its column; a scatter-min writes it there (the
    entries after it that share the column, not kept, carry larger indices and lose). Stable
    by construction and several times cheaper than a sort on CPU.

    Returns:
        ``(order, valid)``: column indices into ``keep``'s last axis and which are real.

    Shapes:
        keep: [E, N, C], fill: broadcasts to [E, N, 1] -> [E, N, K], [E, N, K]
    """
    e, n, cols = keep.shape
    rank = keep.cumsum(2)  # [E, N, C]: the 1-based column of a kept entry; column 0 takes the rest
    count = rank[..., -1:] if cols else torch.zeros((e, n, 1), dtype=torch.long, device=keep.device)
    k = max(int(count.max()), 1) if count.numel() else 1
    order = torch.full((e, n, k + 1), cols, dtype=torch.long, device=keep.device)
    if cols:
        index = torch.arange(cols, device=keep.device).expand_as(rank)
        order = order.scatter_reduce_(2, rank, index, "amin")
    order = order[..., 1:]
    valid = torch.arange(1, k + 1, device=keep.device) <= count
    return torch.where(valid, order, fill).contiguous(), valid


def row_sum(x: Tensor) -> Tensor:
    """Sum over the last axis, term by term in order. ``sum`` groups terms by the row length,
    which for padded neighbour lists the whole batch sets; a running sum gives a row the same
    bits whatever its padding (trailing zeros add nothing). Shapes: [..., K] -> [...]"""
    return x.cumsum(-1)[..., -1]


def clip(x: Tensor, y: Tensor, limit: float) -> tuple[Tensor, Tensor]:
    """Scale vectors longer than ``limit`` back onto the disc. Shapes: [...] -> [...], [...]."""
    # limit / max(norm, limit) is exactly 1 inside the disc and limit / norm outside.
    factor = limit / torch.addcmul(x * x, y, y).sqrt_().clamp_min_(limit)
    return x * factor, y * factor
