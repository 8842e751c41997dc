"""Exact visibility from many points at once, traced block by block (used by ``sim.blockvis``).

From a target ``t`` the plane is cut into four closed quadrants; in each, a ray is named by
``u = Y / (X + Y)`` in ``[0, 1]`` (``X, Y >= 0`` the coordinates relative to ``t`` with the
quadrant's signs), which grows with the ray's angle. A ray that enters a unit block comes
from the block on its left or the one below (rays are monotone in a quadrant), so the set of
rays that reach a block unblocked, its *window* (a union of ``u`` intervals), follows from its
two neighbours' windows by removing the ``u`` ranges of the obstacle pieces inside them. Blocks
are visited in order of L1 distance from ``t``'s block, every target and quadrant together,
one numpy batch per distance; only blocks with a non-empty window are visited, so the work
follows the visible area rather than the map's.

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

AMBIGUOUS, BLOCKED, VISIBLE = 0, 1, 2


@dataclass(frozen=True)
class GridCsr:
    """Items listed per grid block ``i * height + j``: ``data[start[g]:start[g] + count[g]]``."""

    start: np.ndarray
    count: np.ndarray
    data: np.ndarray  # [N, k] float64 boxes (k = 4) or points (k = 2)
    ids: np.ndarray  # [N] int64 caller's id of each item

    @classmethod
    def build(cls, n_blocks: int, block: np.ndarray, data: np.ndarray, ids: np.ndarray) -> "GridCsr":
        order = np.argsort(block, kind="stable")
        count = np.bincount(block, minlength=n_blocks)
        return cls(np.cumsum(count) - count, count, data[order], ids[order])


def expand(start: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flatten ragged ranges: ``(i, start[i] + k)`` for ``k < count[i]``. Shapes: [n] -> [S], [S]."""
    owner = np.repeat(np.arange(len(start)), count)
    offset = np.cumsum(count) - count
    return owner, np.repeat(start - offset, count) + np.arange(len(owner))


def unique(a: np.ndarray, inverse: bool = False):
    """Sorted distinct values (and each value's index among them), by one sort.

    ``np.unique`` is slower by two orders of magnitude on this numpy for integer keys.
    """
    srt = np.sort(a)
    out = srt[np.append(True, srt[1:] != srt[:-1])] if len(srt) else srt
    return (out, np.searchsorted(out, a)) if inverse else out


def _ranges(owner: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``start, count`` of each of ``n`` groups in an owner-sorted array. Shapes: [S] -> [n], [n]."""
    count = np.bincount(owner, minlength=n)
    return np.cumsum(count) - count, count


def subtract(w: tuple[np.ndarray, ...], b_own: np.ndarray, b_lo: np.ndarray,
             b_hi: np.ndarray, flags: bool = True) -> tuple[np.ndarray, ...]:
    """Per owner, disjoint window intervals minus the union of blocker intervals.

    A window is ``(own, lo, hi, lo_hard, hi_hard)``: an end is *hard* where a blocker made it,
    *soft* where only a block edge did (the rays beyond it go to another block). Returns the
    positive-length pieces in the same form, touching pieces merged, sorted by owner, then
    position. Without ``flags`` every end comes back soft.

    Shapes: w 5 x [nw], blockers 3 x [nb] -> 5 x [m]
    """
    w_own, w_lo, w_hi, w_lh, w_hh = w
    nw, nb = len(w_lo), len(b_lo)
    pos = np.concatenate([w_lo, w_hi, b_lo, b_hi])
    own = np.concatenate([w_own, w_own, b_own, b_own])
    # u is in [0, 1]: one float key sorts well enough where only gaps above ~1e-10 matter (the
    # 1e-6 rectangles); the 1e-9 ones (``flags``) need the exact order.
    order = np.lexsort((pos, own)) if flags else np.argsort(own * 2.0 + pos, kind="stable")
    # One running count: windows open (+1), blockers open (+2^20); a piece is in the result
    # where some window is open and no blocker (the count is then 1).
    step = np.repeat(np.array([1, -1, 1 << 20, -(1 << 20)], dtype=np.int64), [nw, nw, nb, nb])
    pos, own = pos[order], own[order]
    count = np.cumsum(step[order])
    seg = (count[:-1] == 1) & (own[:-1] == own[1:]) & (pos[1:] > pos[:-1])
    k = np.flatnonzero(seg)
    if not flags:
        none = np.zeros(len(k), dtype=bool)
        return merge((own[k], pos[k], pos[k + 1], none, none))
    hard = np.concatenate([w_lh, w_hh, np.ones(2 * nb, dtype=bool)])[order]
    # An end is hard if any event at its position is.
    group = np.ones(len(pos), dtype=bool)
    group[1:] = (own[1:] != own[:-1]) | (pos[1:] != pos[:-1])
    first = np.flatnonzero(group)
    hard = np.maximum.reduceat(hard, first)[np.cumsum(group) - 1]
    return merge((own[k], pos[k], pos[k + 1], hard[k], hard[k + 1]))


def merge(w: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Join touching intervals of an owner-then-position sorted window list. Shapes: 5 x [n] -> 5 x [m]."""
    own, lo, hi, lh, hh = w
    if len(lo) == 0:
        return w
    new = np.ones(len(lo), dtype=bool)
    new[1:] = (own[1:] != own[:-1]) | (lo[1:] > hi[:-1])
    first = np.flatnonzero(new)
    last = np.append(first[1:] - 1, len(lo) - 1)
    return own[first], lo[first], hi[last], lh[first], hh[last]


def _frame(box: np.ndarray, px: np.ndarray, py: np.ndarray, tx: np.ndarray, ty: np.ndarray):
    """Boxes in a target's quadrant frame, clipped to ``X, Y >= 0``.

    ``px``/``py``: whether the quadrant's x/y sign is positive. The same subtractions as for
    every other box, so coordinates shared by a cell and a piece stay equal.

    Shapes: [n, 4], [n] x 4 -> 4 x [n]
    """
    x0, y0, x1, y1 = (np.ascontiguousarray(box[:, c]) for c in range(4))
    return (np.maximum(np.where(px, x0 - tx, tx - x1), 0.0), np.maximum(np.where(py, y0 - ty, ty - y1), 0.0),
            np.where(px, x1 - tx, tx - x0), np.where(py, y1 - ty, ty - y0))


def _u(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return y / (x + y)


@dataclass(frozen=True)
class Traced:
    """What ``trace`` found; one row per (target, cell or point, quadrant) it evaluated.

    Attributes:
        cell_target, cell: which pair a row is about (cell ids are the caller's).
        seen: some ray to the cell's part in this quadrant avoids the 1e-6 rectangles.
        clear: every segment from the part to the target avoids the closed 1e-9 rectangles.
        touched: some segment certainly meets a closed 1e-9 rectangle.
        parts: into how many quadrants of the target the whole cell reaches.
        point_target, point, point_state: VISIBLE, BLOCKED or AMBIGUOUS against the open
            1e-9 rectangles (the kernel ``geometry.segment_hits_rect`` decides ties).
    """

    cell_target: np.ndarray
    cell: np.ndarray
    seen: np.ndarray
    clear: np.ndarray
    touched: np.ndarray
    parts: np.ndarray
    point_target: np.ndarray
    point: np.ndarray
    point_state: np.ndarray


def trace(width: int, height: int, targets: np.ndarray, active: np.ndarray, pieces: GridCsr,
          cells: GridCsr, points: GridCsr | None, symmetric: bool = False, delta: float = 1e-10,
          delta9: float = 1e-14) -> Traced:
    """Trace every active target's visibility through the block grid (see the module docstring).

    Args:
        width, height: the grid.
        targets: the points to see from.
        active: which targets to trace (the others see nothing).
        pieces: per block, the parts of the blocking rectangles inside it: rows
            ``(box 1e-9, box 1e-6)``, the first of positive area (the second may be empty).
        cells: per block, the cells whose visibility is asked (inside the block).
        points: per block, points (in the closed block) whose visibility is asked, or None.
        symmetric: the points are the targets (ids alike): ask each pair from one end only.
        delta, delta9: tolerances in ``u`` below which a decision counts as a tie, for the
            1e-6 and the 1e-9 rectangles (their offsets seen from 100 blocks are ~1e-13).

    Returns:
        The per-quadrant results (``Traced``).

    Shapes:
        targets [T, 2], active [T]
    """
    t_idx = np.repeat(np.flatnonzero(active), 4)
    q = np.tile(np.arange(4), int(active.sum()))
    sx = np.where(q & 1, -1.0, 1.0)
    sy = np.where(q & 2, -1.0, 1.0)
    tx, ty = targets[t_idx, 0], targets[t_idx, 1]
    fx = np.where(sx > 0, tx - np.floor(tx), np.ceil(tx) - tx)
    fy = np.where(sy > 0, ty - np.floor(ty), np.ceil(ty) - ty)
    bi = np.where(sx > 0, np.floor(tx), np.ceil(tx) - 1).astype(np.int64)
    bj = np.where(sy > 0, np.floor(ty), np.ceil(ty) - 1).astype(np.int64)
    six, siy = sx.astype(np.int64), sy.astype(np.int64)

    def inside(tq, a, b):
        i, j = bi[tq] + six[tq] * a, bj[tq] + siy[tq] * b
        return (i >= 0) & (i < width) & (j >= 0) & (j < height), i * height + j

    tq = np.arange(len(t_idx))
    a = np.zeros(len(tq), np.int64)
    b = np.zeros(len(tq), np.int64)
    ok, _ = inside(tq, a, b)
    tq, a, b = tq[ok], a[ok], b[ok]
    n = len(tq)
    soft = np.zeros(n, dtype=bool)
    w6 = (np.arange(n), np.zeros(n), np.ones(n), soft, soft)
    w9 = w6
    out_c, out_p = [], []
    while len(tq):
        _, g = inside(tq, a, b)
        step = _step(tq, a, b, g, w6, w9, sx, sy, tx, ty, fx, fy, pieces, cells, points,
                     delta, delta9, t_idx if symmetric else None)
        c_rows, p_rows, (tq, a, b, w6, w9) = step
        c_rows[0][:] = t_idx[c_rows[0]]
        out_c.append(c_rows)
        if p_rows is not None:
            p_rows[0][:] = t_idx[p_rows[0]]
            out_p.append(p_rows)
        keep, _ = inside(tq, a, b)
        tq, a, b, w6, w9 = _keep(keep, tq, a, b, w6, w9)
    cat = lambda rows, k, dtype: (np.concatenate([r[k] for r in rows]) if rows  # noqa: E731
                                  else np.zeros(0, dtype))
    return Traced(cat(out_c, 0, np.int64), cat(out_c, 1, np.int64), cat(out_c, 2, bool),
                  cat(out_c, 3, bool), cat(out_c, 4, bool), cat(out_c, 5, np.int8), cat(out_p, 0, np.int64),
                  cat(out_p, 1, np.int64), cat(out_p, 2, np.int8))


def _keep(keep, tq, a, b, w6, w9):
    """Drop the items ``~keep`` and renumber the windows' owners."""
    new = np.cumsum(keep) - 1
    tq, a, b = tq[keep], a[keep], b[keep]
    out = []
    for w in (w6, w9):
        m = keep[w[0]]
        out.append((new[w[0][m]],) + tuple(x[m] for x in w[1:]))
    return tq, a, b, out[0], out[1]


def _step(tq, a, b, g, w6, w9, sx, sy, tx, ty, fx, fy, pieces, cells, points, delta, delta9, t_idx):
    """One L1 distance: test the cells and points of the visited blocks, pass the windows on."""
    n = len(tq)
    own, k = expand(pieces.start[g], pieces.count[g])
    f = tq[own]
    px, py, ftx, fty = sx[f] > 0, sy[f] > 0, tx[f], ty[f]
    x0, y0, x1, y1 = _frame(pieces.data[k, :4], px, py, ftx, fty)
    ok = (x1 > x0) & (y1 > y0)
    own, k, x0, y0, x1, y1 = own[ok], k[ok], x0[ok], y0[ok], x1[ok], y1[ok]
    a0, b0, a1, b1 = _frame(pieces.data[k, 4:], px[ok], py[ok], ftx[ok], fty[ok])
    # The 1e-6 piece lies inside the 1e-9 one: it is before a cell whenever that one is.
    p = {"own": own, "x1": x1, "y1": y1, "lo9": _u(x1, y0), "hi9": _u(x0, y1),
         "ok6": (a1 > a0) & (b1 > b0), "lo6": _u(a1, b0), "hi6": _u(a0, b1)}
    c_rows = _cells(tq, g, w6, w9, p, sx, sy, tx, ty, cells, delta, delta9)
    p_rows = None if points is None else _points(tq, g, w9, p, sx, sy, tx, ty, points, delta9, t_idx)
    k6 = p["ok6"]
    blockers = ((own[k6], p["lo6"][k6], p["hi6"][k6]), (own, p["lo9"], p["hi9"]))

    # Pass the windows on: rays leave through the right edge (u below the corner's) or the top.
    xa0, xa1 = np.maximum(a - fx[tq], 0.0), a + 1 - fx[tq]
    yb0, yb1 = np.maximum(b - fy[tq], 0.0), b + 1 - fy[tq]
    uc, ur, ut = _u(xa1, yb1), _u(xa1, yb0), _u(xa0, yb1)
    nxt = []
    for w, bl, flags in zip((w6, w9), blockers, (False, True)):
        own, lo, hi, lh, hh = subtract(w, *bl, flags)
        parts = []
        for side, (clo, chi) in enumerate(((ur, uc), (uc, ut))):
            cl, ch = clo[own], chi[own]
            l2, h2 = np.maximum(lo, cl), np.minimum(hi, ch)
            m = h2 > l2
            parts.append((own[m], side, l2[m], h2[m], (lh & (lo >= cl))[m], (hh & (hi <= ch))[m]))
        nxt.append(parts)
    # New items: (tq, a + 1, b) from the right edge, (tq, a, b + 1) from the top edge.
    key_a = np.concatenate([a + 1, a])
    key_b = np.concatenate([b, b + 1])
    key_t = np.concatenate([tq, tq])
    span = int(max(a.max(initial=0), b.max(initial=0))) + 2
    key = (key_t * span + key_a) * span + key_b
    # Both halves are sorted already (items are, and a + b is the same for all): timsort merges.
    srt = np.sort(key, kind="stable")
    uniq = srt[np.append(True, srt[1:] != srt[:-1])] if len(srt) else srt
    inv = np.searchsorted(uniq, key)
    new_tq, new_a, new_b = uniq // (span * span), (uniq // span) % span, uniq % span
    windows = []
    for exact, parts in enumerate(nxt):
        own = np.concatenate([inv[p[0] + p[1] * n] for p in parts])
        cols = [np.concatenate([p[k] for p in parts]) for k in (2, 3, 4, 5)]
        order = np.lexsort((cols[0], own)) if exact else np.argsort(own * 2.0 + cols[0], kind="stable")
        windows.append(merge((own[order],) + tuple(c[order] for c in cols)))
    has = np.zeros(len(uniq), dtype=bool)
    has[windows[0][0]] = True
    tq2, a2, b2, w6n, w9n = _keep(has, new_tq, new_a, new_b, windows[0], windows[1])
    return c_rows, p_rows, (tq2, a2, b2, w6n, w9n)


def _cells(tq, g, w6, w9, p, sx, sy, tx, ty, cells, delta, delta9):
    """Per (item, cell) of the visited blocks: seen (1e-6), clear and touched (1e-9)."""
    n = len(tq)
    own, k = expand(cells.start[g], cells.count[g])
    f = tq[own]
    x0, y0, x1, y1 = _frame(cells.data[k], sx[f] > 0, sy[f] > 0, tx[f], ty[f])
    ok = (x1 > x0) & (y1 > y0)
    own, k, x0, y0, x1, y1 = own[ok], k[ok], x0[ok], y0[ok], x1[ok], y1[ok]
    ulo, uhi = _u(x1, y0), _u(x0, y1)
    m = len(own)
    # Pieces before the cell: left of it or below it in the quadrant frame.
    ps, pc = _ranges(p["own"], n)
    t_, pi = expand(ps[own], pc[own])
    front = (p["x1"][pi] <= x0[t_]) | (p["y1"][pi] <= y0[t_])
    t_, pi = t_[front], pi[front]

    # Clear: the windows cover the cell's rays, with no blocker-made end and no piece before
    # the cell within delta9 of them; touched: a gap or a piece overlap wider than delta9.
    _, w_lo, w_hi, w_lh, w_hh = w9
    ws, wc = _ranges(w9[0], n)
    s, wi = expand(ws[own], wc[own])
    lo, hi = np.maximum(w_lo[wi], ulo[s]), np.minimum(w_hi[wi], uhi[s])
    inw = hi > lo
    plo, phi = p["lo9"][pi], p["hi9"][pi]
    gap = (uhi - ulo) - np.bincount(s[inw], weights=(hi - lo)[inw], minlength=m)
    over = np.minimum(phi, uhi[t_]) - np.maximum(plo, ulo[t_])
    touched = (gap > delta9) | (np.bincount(t_, weights=over > delta9, minlength=m) > 0)
    a_, b_ = ulo[s] - delta9, uhi[s] + delta9
    hard = (w_lh[wi] & (w_lo[wi] >= a_) & (w_lo[wi] <= b_)) | (w_hh[wi] & (w_hi[wi] >= a_) & (w_hi[wi] <= b_))
    near = (phi >= ulo[t_] - delta9) & (plo <= uhi[t_] + delta9)
    clear = ((gap <= delta9) & (np.bincount(s, weights=hard, minlength=m) == 0)
             & (np.bincount(t_, weights=near, minlength=m) == 0))
    # Seen: the 1e-6 windows, clipped to the cell's rays, minus the pieces before it.
    # A part clear of the 1e-9 rectangles sees the target: only the others are traced here.
    ask = np.flatnonzero(~(clear & ~touched))
    ws, wc = _ranges(w6[0], n)
    s, wi = expand(ws[own[ask]], wc[own[ask]])
    s = ask[s]
    lo, hi = np.maximum(w6[1][wi], ulo[s]), np.minimum(w6[2][wi], uhi[s])
    f6 = p["ok6"][pi]
    t6, p6 = t_[f6], pi[f6]
    shaded = np.bincount(t6, minlength=m) > 0
    plain = (hi > lo) & ~shaded[s]
    seen = clear & ~touched
    seen |= np.bincount(s[plain], weights=(hi - lo)[plain], minlength=m) > delta
    cut = (hi > lo) & shaded[s]
    none = np.zeros(int(cut.sum()), dtype=bool)
    vs, vlo, vhi, _, _ = subtract((s[cut], lo[cut], hi[cut], none, none), t6, p["lo6"][p6], p["hi6"][p6], False)
    seen |= np.bincount(vs, weights=vhi - vlo, minlength=m) > delta

    # How many quadrants the whole cell reaches into (a cell on the target's row or column is
    # split): a cell is clear when all its parts are.
    box, ttx, tty = cells.data[k], tx[tq[own]], ty[tq[own]]
    parts = (((box[:, 2] > ttx).astype(np.int8) + (box[:, 0] < ttx))
             * ((box[:, 3] > tty).astype(np.int8) + (box[:, 1] < tty)))
    return [tq[own].copy(), cells.ids[k], seen, clear & ~touched, touched, parts]


def _points(tq, g, w9, p9, sx, sy, tx, ty, points, delta, t_idx):
    """Per (item, point) of the visited blocks: VISIBLE, BLOCKED or AMBIGUOUS (open 1e-9 rects).

    Visibility is symmetric: with ``t_idx`` (the points are the targets), each pair is asked
    from its lower-numbered end only.
    """
    n = len(tq)
    own, k = expand(points.start[g], points.count[g])
    if t_idx is not None:
        later = points.ids[k] > t_idx[tq[own]]
        own, k = own[later], k[later]
    f = tq[own]
    xy = points.data[k]
    x = np.where(sx[f] > 0, xy[:, 0] - tx[f], tx[f] - xy[:, 0])
    y = np.where(sy[f] > 0, xy[:, 1] - ty[f], ty[f] - xy[:, 1])
    ok = (x >= 0) & (y >= 0) & (x + y > 0)
    own, k, x, y = own[ok], k[ok], x[ok], y[ok]
    u = _u(x, y)
    m = len(own)
    w_own, w_lo, w_hi, w_lh, w_hh = w9
    ws, wc = _ranges(w_own, n)
    s, wi = expand(ws[own], wc[own])
    lo, hi = w_lo[wi], w_hi[wi]
    lo_ok = (lo <= u[s] - delta) | (~w_lh[wi] & (lo <= u[s]))
    hi_ok = (hi >= u[s] + delta) | (~w_hh[wi] & (hi >= u[s]))
    inner = np.bincount(s, weights=lo_ok & hi_ok, minlength=m) > 0
    loose = np.bincount(s, weights=(lo - delta <= u[s]) & (u[s] <= hi + delta), minlength=m) > 0
    ps, pc = _ranges(p9["own"], n)
    t_, pi = expand(ps[own], pc[own])
    front = (p9["x1"][pi] <= x[t_]) | (p9["y1"][pi] <= y[t_])
    t_, pi = t_[front], pi[front]
    plo, phi = p9["lo9"], p9["hi9"]
    strict = np.bincount(t_, weights=(plo[pi] + delta < u[t_]) & (u[t_] < phi[pi] - delta), minlength=m) > 0
    touch = np.bincount(t_, weights=(plo[pi] - delta <= u[t_]) & (u[t_] <= phi[pi] + delta), minlength=m) > 0
    state = np.full(m, AMBIGUOUS, dtype=np.int8)
    state[inner & ~touch] = VISIBLE
    state[~loose | strict] = BLOCKED
    return [tq[own].copy(), points.ids[k], state]
