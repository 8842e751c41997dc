"""Compiled loops of the collision-free navigator (``sim.crowd``): one step, and the clearance check.

The stages are the ones ``sim.crowd.simulator`` describes; these loops visit one agent at a time.
Agents go by their flat index ``e N + i``. The neighbour list has compressed rows (``start``,
``partner``): the alive partners closer than the cutoff of every alive agent, in ascending slot
order whatever found them (all pairs or a uniform grid). So every sum over partners runs in the
same order, and no environment reads another's agents: a result depends neither on the search
nor on the batch. An agent's obstacles are the ones the per-block table lists for its block.

No ``fastmath``: the guarantees rest on exact IEEE arithmetic (a lone agent's step is its
desired one bit for bit; the check's margins are sized to its rounding). The closed forms live
here too, not in a module of their own: numba's cache notices changes to the cached function's
own file only, so a compiled callee in another file could go stale in the cache.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# The NavigatorConfig fields of ``step``'s ``params`` tuple, in its order (floats throughout).
PARAMS = ("radius", "v_max", "dt", "k", "tau0", "p", "xi", "sensing_radius", "ttc_iterations", "tau_min",
          "disc_min", "avoidance_cap", "projection_iterations", "relaxation", "contact_spin", "perturbation",
          "tolerance", "max_halvings")

# Guards divisions by squared lengths. It is far below any length that matters, so a
# zero-length motion yields γ = 0 exactly instead of 0/0.
TINY = 1e-300

# The largest τ/τ0 that still counts as a hit: e^{-600} is below any sum it could join.
_Q_FAR = 600.0

# Cell offsets that visit every pair of neighbouring grid cells once: the cell itself and
# half of its eight neighbours.
_FORWARD = ((0, 0), (1, -1), (1, 0), (1, 1), (0, 1))


@numba.njit(cache=True)
def _clip(x: float, y: float, limit: float) -> tuple[float, float]:
    """Scale a vector longer than ``limit`` back onto the disc (exactly unchanged inside it)."""
    factor = limit / max(math.sqrt(x * x + y * y), limit)
    return x * factor, y * factor


@numba.njit(cache=True)
def _pair_min_distance(px: float, py: float, dx: float, dy: float) -> float:
    """Minimum of ``|p + γ d|`` over ``γ ∈ [0, 1]`` (closed form of the quadratic): two discs
    moving on straight lines stay apart along the step iff this, for their relative start ``p``
    and relative displacement ``d``, is at least the sum of their radii."""
    gamma = min(max(-(px * dx + py * dy) / (dx * dx + dy * dy + TINY), 0.0), 1.0)
    cx, cy = px + gamma * dx, py + gamma * dy
    return math.sqrt(cx * cx + cy * cy)


@numba.njit(cache=True)
def _linf_gap(gamma: float, ax: float, ay: float, dx: float, dy: float, x0: float, y0: float, x1: float,
              y1: float) -> float:
    """L∞ distance from ``a + γ d`` (γ clamped to [0, 1]) to the solid rectangle."""
    g = min(max(gamma, 0.0), 1.0)
    qx, qy = ax + g * dx, ay + g * dy
    return max(max(max(x0 - qx, qx - x1), 0.0), max(max(y0 - qy, qy - y1), 0.0))


@numba.njit(cache=True)
def _ratio(num: float, den: float) -> float:
    """A candidate γ; 0 (the start, a candidate anyway) where the lines are parallel."""
    return num / den if den != 0 else 0.0


@numba.njit(cache=True)
def _segment_rect_linf(ax: float, ay: float, dx: float, dy: float, x0: float, y0: float, x1: float,
                       y1: float) -> float:
    """Exact Chebyshev (L∞) distance between the segment ``a + γ d`` and a solid rectangle.

    Along the segment ``max(gap_x(γ), gap_y(γ))`` is convex and piecewise linear; its minimum
    lies at an end, a kink of one gap (the segment crossing a side's line) or where two linear
    pieces of the gaps cross: the least over these ten candidates.
    """
    u0, v0, u1, v1 = x0 - ax, y0 - ay, x1 - ax, y1 - ay  # the sides relative to the start
    best = min(_linf_gap(0.0, ax, ay, dx, dy, x0, y0, x1, y1), _linf_gap(1.0, ax, ay, dx, dy, x0, y0, x1, y1))
    for gamma in (_ratio(u0, dx), _ratio(u1, dx), _ratio(v0, dy), _ratio(v1, dy), _ratio(u0 - v0, dx - dy),
                  _ratio(u0 + v1, dx + dy), _ratio(u1 + v0, dx + dy), _ratio(u1 - v1, dx - dy)):
        best = min(best, _linf_gap(gamma, ax, ay, dx, dy, x0, y0, x1, y1))
    return best


@numba.njit(cache=True)
def _point_rect_distance(qx: float, qy: float, x0: float, y0: float, x1: float, y1: float) -> float:
    ox, oy = qx - min(max(qx, x0), x1), qy - min(max(qy, y0), y1)
    return math.sqrt(ox * ox + oy * oy)


@numba.njit(cache=True)
def _segment_rect_distance(ax: float, ay: float, dx: float, dy: float, x0: float, y0: float, x1: float,
                           y1: float) -> float:
    """Exact Euclidean distance between the segment ``a + γ d`` and a solid rectangle.

    For disjoint convex sets the minimum is attained between a vertex of one and the other set:
    the least of the two end-to-rectangle and four corner-to-segment distances. A slab test
    makes it 0 when the segment crosses the rectangle.
    """
    dist = min(_point_rect_distance(ax, ay, x0, y0, x1, y1), _point_rect_distance(ax + dx, ay + dy, x0, y0, x1, y1))
    for cx, cy in ((x0, y0), (x1, y0), (x0, y1), (x1, y1)):
        dist = min(dist, _pair_min_distance(ax - cx, ay - cy, dx, dy))
    # The parameter interval inside each axis' slab; with a zero component the whole line is
    # inside that slab or outside it.
    t_in, t_out = 0.0, 1.0
    for a, d, lo, hi in ((ax, dx, x0, x1), (ay, dy, y0, y1)):
        if d != 0:
            t_lo, t_hi = (lo - a) / d, (hi - a) / d
            t_in, t_out = max(t_in, min(t_lo, t_hi)), min(t_out, max(t_lo, t_hi))
        elif not (lo <= a and a <= hi):
            return dist
    return 0.0 if t_in <= t_out else dist


@numba.njit(cache=True)
def _ttc_gradient(px: float, py: float, d2: float, ux: float, uy: float, rr: float, k: float, tau0: float,
                  p: float, tau_min: float, disc_min: float) -> tuple[float, float]:
    """Gradient w.r.t. ``u_i`` of the time-to-collision energy ``k τ^{-p} e^{-τ/τ0}`` of one pair.

    ``τ`` is the first time at which discs at relative position ``p`` (``|p|² = d2``) with
    relative velocity ``u`` touch (Karamouzas et al. 2014, 2017); with ``disc = b² − a c``
    (``a = |u|²``, ``b = p·u``, ``c = |p|² − R²``, ``rr = R²``), ``∂τ/∂u_i = τ (p + τ u) /
    sqrt(disc)``: descending the energy pushes ``u_i`` along the relative position at contact.
    Pairs that never touch, or not within ``_Q_FAR τ0``, give 0. ``τ`` is clamped below by
    ``tau_min`` (singular at contact, which the hard constraints handle) and ``sqrt(disc)`` by
    ``disc_min`` (grazing encounters are singular too). The gradient w.r.t. ``u_j`` is minus it.
    """
    b = px * ux + py * uy
    if not b < 0:
        return 0.0, 0.0
    a = ux * ux + uy * uy
    c = d2 - rr
    disc = b * b - a * c
    if not disc > 0:
        return 0.0, 0.0
    root = math.sqrt(disc)
    # c / (root − b) is the stable form of (−b − root) / a; root − b > 0 as b < 0.
    tau_far = _Q_FAR * tau0
    tau = min(max(max(c, 0.0) / (root - b), tau_min), tau_far)
    if not tau < tau_far:
        return 0.0, 0.0
    # k τ^{-p} e^{-τ/τ0} (p/τ + 1/τ0) τ = k e^{-τ/τ0} (p + τ/τ0) τ^{-p}.
    q = tau / tau0
    scale = (math.exp(-q) * (q + p) * tau ** -p) / max(root, disc_min) * -k
    return scale * (px + tau * ux), scale * (py + tau * uy)


@numba.njit(cache=True)
def _grid_cell(x: float, size: float, cells: int) -> int:
    """Cell of coordinate ``x`` along an axis of ``cells`` cells of ``size``, clamped (outside
    the map: the nearest cell)."""
    return int(min(max(np.floor(x / size), 0.0), cells - 1.0))


@numba.njit(cache=True)
def neighbours(pos: np.ndarray, alive: np.ndarray, cutoff: float, dense: bool, width: int,
               height: int) -> tuple[np.ndarray, np.ndarray]:
    """The alive partners closer than ``cutoff`` of every alive agent, in ascending slot order.

    The candidates of an agent are the agents in the 3×3 cells around its own of a uniform grid
    of cell size ``cutoff``, which hold every partner that close; each pair is tested once.
    Dense is the grid of one cell: every alive agent is a candidate (with tens of agents cheaper
    than any search). Sorting each agent's partners makes every search give the same lists.

    Returns:
        ``(start, partner)``: agent ``a``'s partners (flat indices) are
        ``partner[start[a]:start[a + 1]]``; dead agents have none.

    Shapes:
        pos: [E, N, 2], alive: [E, N] -> [E N + 1], [P]
    """
    n_env, n = alive.shape
    cut2 = cutoff * cutoff
    gx, gy = (1, 1) if dense else (max(math.ceil(width / cutoff), 1), max(math.ceil(height / cutoff), 1))
    count = np.zeros(n_env * n + 1, dtype=np.int64)
    lower, upper = np.empty(8 * n_env * n + 8, dtype=np.int64), np.empty(8 * n_env * n + 8, dtype=np.int64)
    cell = np.zeros(n, dtype=np.int64)
    first = np.zeros(gx * gy + 1, dtype=np.int64)  # agents of grid cell c: member[first[c]:first[c + 1]]
    fill = np.zeros(gx * gy, dtype=np.int64)
    member = np.empty(n, dtype=np.int64)
    mx, my = np.empty(n), np.empty(n)  # their positions, in the same order
    found = 0
    for e in range(n_env):
        # A counting sort of the alive agents by cell, ascending slots within a cell.
        first[:] = 0
        for i in range(n):
            if alive[e, i]:
                cell[i] = _grid_cell(pos[e, i, 0], cutoff, gx) * gy + _grid_cell(pos[e, i, 1], cutoff, gy)
                first[cell[i] + 1] += 1
        for c in range(gx * gy):
            first[c + 1] += first[c]
            fill[c] = first[c]
        for i in range(n):
            if alive[e, i]:
                member[fill[cell[i]]] = i
                mx[fill[cell[i]]], my[fill[cell[i]]] = pos[e, i, 0], pos[e, i, 1]
                fill[cell[i]] += 1
        for s in range(first[gx * gy]):
            if found + n > len(lower):
                lower, upper = _grown(lower, found, n), _grown(upper, found, n)
            i, x, y = member[s], mx[s], my[s]
            cx, cy = cell[i] // gy, cell[i] % gy
            for o in range(5):  # the own cell's later agents, then the forward half of the 3×3
                ux, uy = cx + _FORWARD[o][0], cy + _FORWARD[o][1]
                if ux < 0 or ux >= gx or uy < 0 or uy >= gy:
                    continue
                for t in range(s + 1 if o == 0 else first[ux * gy + uy], first[ux * gy + uy + 1]):
                    dx, dy = x - mx[t], y - my[t]
                    if dx * dx + dy * dy < cut2:
                        j = member[t]
                        lower[found], upper[found] = e * n + min(i, j), e * n + max(i, j)
                        count[e * n + i + 1] += 1
                        count[e * n + j + 1] += 1
                        found += 1
    for a in range(n_env * n):
        count[a + 1] += count[a]
    start, at = count, count[:-1].copy()
    partner = np.empty(2 * found, dtype=np.int64)
    for f in range(found):  # both directions, in the order found
        partner[at[lower[f]]] = upper[f]
        partner[at[upper[f]]] = lower[f]
        at[lower[f]] += 1
        at[upper[f]] += 1
    for a in range(n_env * n):  # insertion sort of a few sorted runs (one run when dense)
        for s in range(start[a] + 1, start[a + 1]):
            j, t = partner[s], s
            while t > start[a] and partner[t - 1] > j:
                partner[t] = partner[t - 1]
                t -= 1
            partner[t] = j
    return start, partner


@numba.njit(cache=True)
def _grown(buffer: np.ndarray, used: int, more: int) -> np.ndarray:
    out = np.empty(2 * len(buffer) + more, dtype=buffer.dtype)
    out[:used] = buffer[:used]
    return out


@numba.njit(cache=True)
def _pair_frame(q: np.ndarray, start: np.ndarray, partner: np.ndarray):
    """Offsets ``p_i − p_j``, squared distances, distances and outward unit normals of all pairs.

    The constraint stage and the check share these normals; coincident centres (infeasible
    input only) get a fixed axis, opposite for the two agents.
    """
    size = len(partner)
    dpx, dpy, d2, dist = np.empty(size), np.empty(size), np.empty(size), np.empty(size)
    nx, ny = np.empty(size), np.empty(size)
    for a in range(len(start) - 1):
        for s in range(start[a], start[a + 1]):
            b = partner[s]
            x, y = q[a, 0] - q[b, 0], q[a, 1] - q[b, 1]
            dpx[s], dpy[s], d2[s] = x, y, x * x + y * y
            dist[s] = math.sqrt(d2[s])
            if d2[s] == 0:
                nx[s], ny[s] = (1.0 if b > a else -1.0), 0.0
            else:
                inv = 1.0 / dist[s]
                nx[s], ny[s] = x * inv, y * inv
    return start, partner, dpx, dpy, d2, dist, nx, ny


@numba.njit(cache=True)
def _block(q: np.ndarray, a: int, width: int, height: int) -> int:
    """Row of the per-block rectangle table for agent ``a`` (outside the map: the nearest block)."""
    return _grid_cell(q[a, 0], 1.0, width) * height + _grid_cell(q[a, 1], 1.0, height)


@numba.njit(cache=True)
def _obstacle_frame(q: np.ndarray, live: np.ndarray, width: int, height: int, rects: np.ndarray,
                    table: np.ndarray):
    """Each agent's nearby rectangles with the L∞ distance and normal of its constraint.

    Against obstacles an agent keeps an L∞ clearance r (a square footprint): the free space is
    then exactly the planner's (rectangles inflated by r with square corners, ``sim.paths``), so
    no spot the navigator allows has an infinite shortest distance. The constraint's normal is
    the axis of the larger gap from the rectangle's closest point: that side's line, pushed out
    by r, separates the agent from the inflated rectangle (zero inside the rectangle).
    """
    n_agents, width_k = len(live), table.shape[1]
    count = np.zeros(n_agents, dtype=np.int64)
    index = np.zeros((n_agents, width_k), dtype=np.int64)
    dist, nx, ny = np.empty((n_agents, width_k)), np.empty((n_agents, width_k)), np.empty((n_agents, width_k))
    for a in range(n_agents):
        if not live[a]:
            continue
        qx, qy = q[a, 0], q[a, 1]
        row = _block(q, a, width, height)
        for k in range(width_k):
            j = table[row, k]
            if j >= len(rects):  # the padding of the table
                break
            ox = qx - min(max(qx, rects[j, 0]), rects[j, 2])
            oy = qy - min(max(qy, rects[j, 1]), rects[j, 3])
            index[a, k] = j
            if abs(ox) >= abs(oy):
                dist[a, k], nx[a, k], ny[a, k] = abs(ox), np.sign(ox), 0.0
            else:
                dist[a, k], nx[a, k], ny[a, k] = abs(oy), 0.0, np.sign(oy)
            count[a] = k + 1
    return count, index, dist, nx, ny


@numba.njit(cache=True)
def _preferred(want: np.ndarray, live: np.ndarray, n: int, pairs, sensing: float, perturbation: float,
               v_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Desired displacements, non-finite components zeroed, turned a little, clipped to v_max.

    Slot ``i`` turns by ``perturbation (2 frac(i φ) − 1)`` (golden-ratio sequence): a uniform
    rotation would keep the symmetry of symmetric scenes (a ring stays a ring). Only agents with
    someone within sensing range turn, so a lone agent moves exactly as desired.
    """
    start, dist = pairs[0], pairs[5]
    cos, sin = np.empty(n), np.empty(n)
    for i in range(n):
        angle = perturbation * (2 * (i * 0.6180339887498949 % 1.0) - 1)
        cos[i], sin[i] = math.cos(angle), math.sin(angle)
    vx, vy = np.zeros(len(live)), np.zeros(len(live))
    for a in range(len(live)):
        if not live[a]:
            continue
        wx = want[a, 0] if math.isfinite(want[a, 0]) else 0.0
        wy = want[a, 1] if math.isfinite(want[a, 1]) else 0.0
        crowded = False
        for s in range(start[a], start[a + 1]):
            crowded |= dist[s] < sensing
        if crowded:
            c, si = cos[a % n], sin[a % n]
            wx, wy = c * wx - si * wy, si * wx + c * wy
        vx[a], vy[a] = _clip(wx, wy, v_max)
    return vx, vy


@numba.njit(cache=True)
def _anticipate(vx: np.ndarray, vy: np.ndarray, live: np.ndarray, pairs, sensing: float, radius: float,
                dt: float, k: float, tau0: float, p: float, xi: float, tau_min: float, disc_min: float,
                cap: float, v_max: float, iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """Damped fixed point of ``u = u* − ∇E(u)/ξ`` (the implicit-crowds minimiser), all agents
    updated from the previous iterate; ``cap`` bounds the change ``−∇E/ξ`` (velocity units)."""
    if iterations == 0:
        return vx, vy
    start, partner, dpx, dpy, d2, dist = pairs[0], pairs[1], pairs[2], pairs[3], pairs[4], pairs[5]
    rr = (2 * radius) * (2 * radius)
    sx, sy = vx / dt, vy / dt
    ux, uy = sx.copy(), sy.copy()
    nux, nuy = sx.copy(), sy.copy()
    for it in range(iterations):
        for a in range(len(live)):
            if not live[a]:
                continue
            gx = gy = 0.0
            for s in range(start[a], start[a + 1]):
                if dist[s] < sensing:
                    b = partner[s]
                    hx, hy = _ttc_gradient(dpx[s], dpy[s], d2[s], ux[a] - ux[b], uy[a] - uy[b], rr, k, tau0, p,
                                           tau_min, disc_min)
                    gx += hx
                    gy += hy
            ax, ay = _clip(gx / -xi, gy / -xi, cap)
            if it == 0:
                nux[a], nuy[a] = sx[a] + ax, sy[a] + ay
            else:
                nux[a], nuy[a] = 0.5 * (ux[a] + sx[a] + ax), 0.5 * (uy[a] + sy[a] + ay)
        ux, nux = nux, ux
        uy, nuy = nuy, uy
    dx, dy = np.zeros(len(live)), np.zeros(len(live))
    for a in range(len(live)):
        if live[a]:
            dx[a], dy[a] = _clip(ux[a] * dt, uy[a] * dt, v_max)
    return dx, dy


@numba.njit(cache=True)
def _project(dx: np.ndarray, dy: np.ndarray, q: np.ndarray, live: np.ndarray, pairs, obstacles, width: int,
             height: int, radius: float, v_max: float, relax: float, spin: float,
             iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-agent projection onto the half-planes ``n·d ≥ −gap`` that make the whole motion safe.

    Each agent may close half of a pair's gap (reciprocal responsibility, as in ORCA): the
    constraints decouple per agent, so shrinking one agent's step never breaks a partner's and
    no cluster has to be frozen together. A tangential share of a pair's correction turns both
    agents the same way round each other; walls and obstacles push along their normal. A
    half-plane whose gap exceeds any step (``2 v_max``) never binds and is left out.
    """
    start, nx, ny, dist = pairs[0], pairs[6], pairs[7], pairs[5]
    o_count, o_dist, o_nx, o_ny = obstacles[0], obstacles[2], obstacles[3], obstacles[4]
    most = o_dist.shape[1]
    for a in range(len(live)):
        most = max(most, start[a + 1] - start[a] + o_dist.shape[1])
    gap, hx, hy, px, py = np.empty(most), np.empty(most), np.empty(most), np.empty(most), np.empty(most)
    out_x, out_y = np.zeros(len(live)), np.zeros(len(live))
    for a in range(len(live)):
        if not live[a]:
            continue
        m = 0  # pairs in slot order, then obstacles in table order: the order of every sum
        for s in range(start[a], start[a + 1]):
            g = 0.5 * max(dist[s] - 2 * radius, 0.0)
            if g < 2 * v_max:
                gap[m], hx[m], hy[m] = g, nx[s], ny[s]
                px[m], py[m] = relax * (nx[s] - spin * ny[s]), relax * (ny[s] + spin * nx[s])
                m += 1
        for k in range(o_count[a]):
            g = max(o_dist[a, k] - radius, 0.0)
            if g < 2 * v_max:
                gap[m], hx[m], hy[m] = g, o_nx[a, k], o_ny[a, k]
                px[m], py[m] = relax * o_nx[a, k], relax * o_ny[a, k]
                m += 1
        lo_x, lo_y = min(radius - q[a, 0], 0.0), min(radius - q[a, 1], 0.0)
        hi_x, hi_y = max(width - radius - q[a, 0], 0.0), max(height - radius - q[a, 1], 0.0)
        x, y = dx[a], dy[a]
        for _ in range(iterations):
            cx = cy = 0.0
            for c in range(m):
                short = min(gap[c] + x * hx[c] + y * hy[c], 0.0)  # minus the violation, 0 where it holds
                cx += short * px[c]
                cy += short * py[c]
            last_x, last_y = x, y
            x, y = _clip(min(max(x - cx, lo_x), hi_x), min(max(y - cy, lo_y), hi_y), v_max)
            if x == last_x and y == last_y:
                break  # a sweep is a function of the step alone: a fixed point stays
        # What the sweeps left violated goes by the largest feasible scale of the agent's own
        # step (closed form; scaling keeps the box and the disc).
        scale = 1.0
        for c in range(m):
            closing = -(x * hx[c] + y * hy[c])
            if closing > gap[c]:
                scale = min(scale, gap[c] / max(closing, TINY))
        scale = max(scale, 0.0)
        out_x[a], out_y[a] = x * scale, y * scale
    return out_x, out_y


@numba.njit(cache=True)
def _violators(first: int, last: int, sx: np.ndarray, sy: np.ndarray, q: np.ndarray, live: np.ndarray, pairs,
               obstacles, rects: np.ndarray, width: int, height: int, radius: float, tol: float,
               bad: np.ndarray) -> bool:
    """Marks in ``bad`` the agents ``first..last-1`` whose motion breaks a constraint somewhere
    along the step; whether there is any.

    Never worse than the start: an already-infeasible pair or obstacle may stay, not close in.
    The exact closed forms are evaluated only when a cheap sufficient test fails: the distance
    to a convex set is at least the signed distance to any separating line, here the constraint
    stage's own, ``n·(q − c)``, which is linear along the motion, so its smaller end value
    bounds the whole step from below. The bounds carry a margin far above their rounding, so a
    pass is a pass exactly.
    """
    start, partner, dpx, dpy, dist, nx, ny = pairs[0], pairs[1], pairs[2], pairs[3], pairs[5], pairs[6], pairs[7]
    o_count, o_index, o_dist, o_nx, o_ny = obstacles
    pair_limit, wall_limit = 2 * radius - tol, radius - tol
    worse = False
    for a in range(first, last):
        bad[a] = False
        if not live[a]:
            continue
        x, y = sx[a], sy[a]
        for s in range(start[a], start[a + 1]):
            rx, ry = x - sx[partner[s]], y - sy[partner[s]]
            limit = min(dist[s] - 1e-12, pair_limit)
            if dist[s] + (rx * nx[s] + ry * ny[s]) < limit + 1e-12:
                bad[a] |= _pair_min_distance(dpx[s], dpy[s], rx, ry) < limit
        for k in range(o_count[a]):
            limit = min(o_dist[a, k] - 1e-12, wall_limit)
            if o_dist[a, k] + (x * o_nx[a, k] + y * o_ny[a, k]) < limit + 1e-12:
                j = o_index[a, k]
                bad[a] |= _segment_rect_linf(q[a, 0], q[a, 1], x, y, rects[j, 0], rects[j, 1], rects[j, 2],
                                             rects[j, 3]) < limit
        # The map is convex and the motion straight: the end point decides.
        for begin, move, size in ((q[a, 0], x, width), (q[a, 1], y, height)):
            end = begin + move
            bad[a] |= end < min(begin - 1e-12, wall_limit) or size - end < min(size - begin - 1e-12, wall_limit)
        worse |= bad[a]
    return worse


@numba.njit(cache=True)
def _backtrack(dx: np.ndarray, dy: np.ndarray, n_env: int, n: int, q: np.ndarray, live: np.ndarray, pairs,
               obstacles, rects: np.ndarray, width: int, height: int, radius: float, tol: float,
               max_halvings: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-agent halving of violating steps, then stopping; terminates since all-still is safe.
    One environment at a time: its rounds never depend on another's."""
    sx, sy = dx.copy(), dy.copy()
    scale = np.ones(len(live))
    halvings = np.zeros(len(live), dtype=np.int64)
    bad = np.zeros(len(live), dtype=np.bool_)
    for e in range(n_env):
        while _violators(e * n, (e + 1) * n, sx, sy, q, live, pairs, obstacles, rects, width, height, radius, tol,
                         bad):
            for a in range(e * n, (e + 1) * n):
                if bad[a]:
                    halvings[a] += 1
                    scale[a] = 0.0 if halvings[a] > max_halvings else 0.5 * scale[a]
                    sx[a], sy[a] = dx[a] * scale[a], dy[a] * scale[a]
    return sx, sy


@numba.njit(cache=True)
def step(pos: np.ndarray, alive: np.ndarray, desired: np.ndarray, width: int, height: int, rects: np.ndarray,
         table: np.ndarray, dense: bool, cutoff: float, params: tuple) -> np.ndarray:
    """The collision-free displacements of one step (``sim.crowd.Simulator.step``).

    Args:
        pos, alive, desired: the state and the wished displacements.
        width, height: map size; the boundary is a wall.
        rects: obstacle rectangles ``(x0, y0, x1, y1)``.
        table: per block ``i H + j`` the rectangles that can come within reach of an agent in
            it, padded with ``len(rects)``.
        dense: all-pairs neighbour scan instead of the uniform grid (same result).
        cutoff: neighbour cutoff, ``max(sensing_radius, contact_reach)``.
        params: the ``PARAMS`` of the navigator config, as floats.

    Returns:
        Displacements; 0 for dead slots.

    Shapes:
        pos, desired: [E, N, 2] float64, alive: [E, N] bool, rects: [R, 4] float64,
        table: [W H, Kr] int64 -> [E, N, 2] float64
    """
    (radius, v_max, dt, k, tau0, p, xi, sensing, ttc_iterations, tau_min, disc_min, avoidance_cap,
     projection_iterations, relax, spin, perturbation, tol, max_halvings) = params
    n_env, n = alive.shape
    q, live = pos.reshape(n_env * n, 2), alive.reshape(n_env * n)
    start, partner = neighbours(pos, alive, cutoff, dense, width, height)
    pairs = _pair_frame(q, start, partner)
    obstacles = _obstacle_frame(q, live, width, height, rects, table)
    vx, vy = _preferred(desired.reshape(n_env * n, 2), live, n, pairs, sensing, perturbation, v_max)
    dx, dy = _anticipate(vx, vy, live, pairs, sensing, radius, dt, k, tau0, p, xi, tau_min, disc_min,
                         avoidance_cap * v_max / dt, v_max, int(ttc_iterations))
    dx, dy = _project(dx, dy, q, live, pairs, obstacles, width, height, radius, v_max, relax, spin,
                      int(projection_iterations))
    dx, dy = _backtrack(dx, dy, n_env, n, q, live, pairs, obstacles, rects, width, height, radius, tol,
                        int(max_halvings))
    out = np.empty((n_env * n, 2))
    out[:, 0], out[:, 1] = dx, dy
    return out.reshape(n_env, n, 2)


@numba.njit(cache=True)
def clearance(pos: np.ndarray, alive: np.ndarray, disp: np.ndarray, width: int, height: int, rects: np.ndarray,
              table: np.ndarray, dense: bool, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Smallest pair distance and smallest wall/obstacle distance along the straight motions
    ``pos → pos + disp`` of the alive agents (``sim.crowd.Simulator.clearance``).

    Pairs beyond ``cutoff`` and rectangles not in an agent's table row count as infinitely far;
    the boundary is exact. Obstacle distances are Euclidean (the disc's own clearance).

    Shapes:
        pos, disp: [E, N, 2] float64, alive: [E, N] bool -> [E], [E] float64 (+inf where none)
    """
    n_env, n = alive.shape
    q, d = pos.reshape(n_env * n, 2), disp.reshape(n_env * n, 2)
    start, partner = neighbours(pos, alive, cutoff, dense, width, height)
    pair, wall = np.full(n_env, np.inf), np.full(n_env, np.inf)
    for a in range(n_env * n):
        if not alive[a // n, a % n]:
            continue
        e, x, y = a // n, d[a, 0], d[a, 1]
        for s in range(start[a], start[a + 1]):
            b = partner[s]
            along = _pair_min_distance(q[a, 0] - q[b, 0], q[a, 1] - q[b, 1], x - d[b, 0], y - d[b, 1])
            pair[e] = min(pair[e], along)
        row = _block(q, a, width, height)
        for k in range(table.shape[1]):
            j = table[row, k]
            if j >= len(rects):
                break
            wall[e] = min(wall[e], _segment_rect_distance(q[a, 0], q[a, 1], x, y, rects[j, 0], rects[j, 1],
                                                          rects[j, 2], rects[j, 3]))
        for begin, move, size in ((q[a, 0], x, width), (q[a, 1], y, height)):
            wall[e] = min(wall[e], begin, size - begin, begin + move, (size - begin) - move)
    return pair, wall
