"""Pure batched kernels for the crowd navigator: closed-form distances along straight motions,
the anticipatory time-to-collision energy gradient (Karamouzas et al. 2017) and the uniform
grid neighbour search.

Vectors are passed as separate x and y component tensors (structure of arrays): reductions
over a trailing axis of size 2 dominate the runtime on CPU otherwise. Every function
broadcasts over its inputs and works on float64. A "motion" is the straight segment
``a + γ d`` for ``γ ∈ [0, 1]``; a rectangle is ``(x0, y0, x1, y1)``. These kernels know
nothing about agents, masks or maps; ``sim/crowd.py`` composes them.
"""

from __future__ import annotations

import torch

Tensor = torch.Tensor

# Guards divisions by squared lengths. It is far below any length that matters, so a
# zero-length motion yields γ = 0 exactly instead of 0/0.
TINY = 1e-300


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
                        disc_min: float) -> tuple[Tensor, Tensor]:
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

    Returns:
        ``∂E_ij/∂u_i`` as ``(gx, gy)``; the gradient w.r.t. ``u_j`` is its negative.

    Shapes:
        all [...] (broadcast) -> [...], [...]
    """
    a = ux * ux + uy * uy
    b = px * ux + py * uy
    c = px * px + py * py - radius_sum * radius_sum
    disc = b * b - a * c
    hit = (b < 0) & (disc > 0)
    root = disc.clamp_min(0.0).sqrt()
    # c / (root − b) is the stable form of (−b − root) / a; misses get a harmless τ.
    tau = torch.where(hit, c.clamp_min(0.0) / (root - b).clamp_min(TINY), 1.0).clamp_min(tau_min)
    energy = k * tau.pow(-p) * torch.exp(-tau / tau0)
    scale = torch.where(hit, -energy * (p / tau + 1.0 / tau0) * tau / root.clamp_min(disc_min), 0.0)
    return scale * (px + tau * ux), scale * (py + tau * uy)


def neighbour_candidates(px: torch.Tensor, py: torch.Tensor, alive: torch.Tensor, cell: float, dense: bool,
                grid_shape: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
    """Candidate neighbours: every slot (dense), or the 3×3 cells of a uniform grid.

    Returns:
        ``(flat, mask)``: flat indices ``e * N + j`` of candidates and which are alive others.
        Every pair closer than ``cell`` is among the candidates.

    Shapes:
        px, py, alive: [E, N] -> [E, N, K], [E, N, K]
    """
    e, n = alive.shape
    device = alive.device
    env = torch.arange(e, device=device).unsqueeze(1)
    own = (env * n + torch.arange(n, device=device)).unsqueeze(-1)  # [E, N, 1]
    if dense:
        flat = (env * n).unsqueeze(-1) + torch.arange(n, device=device)
        flat = flat.expand(e, n, n)
        return flat, alive.unsqueeze(2) & alive.unsqueeze(1) & (flat != own)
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
    flat = order[pos].reshape(e, n, -1)
    mask = valid & (flat != own) & alive.unsqueeze(-1)
    return torch.where(mask, flat, own), mask
