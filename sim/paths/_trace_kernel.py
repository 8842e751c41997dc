"""Compiled trace of ``sim.paths.trace``: each target's view, block by block, in L1 order.

One target and quadrant at a time, the blocks at one L1 distance ``d`` from the target's block
are the *items*; each holds two *windows* (the ``u`` intervals of the rays that reach it
unblocked past the 1e-6 and past the 1e-9 rectangles: kinds 0 and 1) as short sorted lists in
a pool. An item tests its cells and points against its windows, removes its pieces' ``u``
ranges from them and hands what is left to the block on its right (rays through its right
edge) and the one above (through its top edge); the next distance holds the blocks that got a
1e-6 window. ``sim.paths.trace``'s docstring describes the geometry.

Every number comes from the same float operations, in the same order, as the batched numpy
form this replaces, so the tolerance decisions and the AMBIGUOUS / BLOCKED / VISIBLE states
are unchanged; interval lists are ordered by exact position.

Written for few reference-count updates: each is an atomic operation, and a helper taking a
dozen arrays, called per cell, costs more in them than the cell's arithmetic. So the hot loops
live in one function per target that owns every buffer, the two window pools are the halves of
one array chosen by parity instead of swapped, and the helpers take scalars or a single array.

The helpers stay in this file: numba's cache (``cache=True``) notices changes to the cached
function's own file only, so a compiled callee in another file could go stale in the cache.
"""

from __future__ import annotations

import numba
import numpy as np

AMBIGUOUS, BLOCKED, VISIBLE = 0, 1, 2
_BLOCKER = float(1 << 20)  # a blocker's weight in `_sweep`'s running count (1: a window open, no blocker)
_JIT = dict(cache=True, error_model="numpy")  # numpy's division semantics: no raising paths in the loops


@numba.njit(**_JIT)
def _u(x: float, y: float) -> float:
    """The ray coordinate ``u = Y / (X + Y)`` of a point in the quadrant frame."""
    return y / (x + y)


@numba.njit(**_JIT)
def _frame(bx0: float, by0: float, bx1: float, by1: float, px: bool, py: bool, tx: float,
           ty: float) -> tuple[float, float, float, float]:
    """A box in the quadrant frame (``px``/``py``: the x/y sign is positive), clipped to ``X, Y >= 0``.

    The same subtractions for every box, so coordinates shared by a cell and a piece stay equal.
    """
    x0 = bx0 - tx if px else tx - bx1
    y0 = by0 - ty if py else ty - by1
    x1 = bx1 - tx if px else tx - bx0
    y1 = by1 - ty if py else ty - by0
    return max(x0, 0.0), max(y0, 0.0), x1, y1


@numba.njit(**_JIT)
def _sweep(ev: np.ndarray, m: int) -> int:
    """Windows minus blockers, from their end events ``ev[:m]`` = ``(position, weight, hard)``.

    A window adds +1 / -1 at its ends, a blocker +-``_BLOCKER``; over the events sorted by
    position the running count is 1 where a window is open and no blocker. The result, the
    maximal runs of positive-length gaps with count 1 (touching pieces come out merged), is
    written over the events as rows ``(lo, hi, lo_hard, hi_hard)``: an end is hard if any
    event at its position is (a blocker made it, or a hard window end lies there). Events at
    one position are taken together, so their order among themselves is irrelevant. Row ``n``
    is written only after at least ``2 n + 1`` events were read.

    Returns:
        The number of pieces.

    Shapes: ev [>= m, 4]
    """
    for i in range(1, m):  # insertion sort: a few events per block
        p, w, h = ev[i, 0], ev[i, 1], ev[i, 2]
        j = i - 1
        while j >= 0 and ev[j, 0] > p:
            ev[j + 1, 0], ev[j + 1, 1], ev[j + 1, 2] = ev[j, 0], ev[j, 1], ev[j, 2]
            j -= 1
        ev[j + 1, 0], ev[j + 1, 1], ev[j + 1, 2] = p, w, h
    n, count, i, inside = 0, 0.0, 0, False
    while i < m:
        p, hard = ev[i, 0], 0.0
        while i < m and ev[i, 0] == p:
            count += ev[i, 1]
            hard = max(hard, ev[i, 2])
            i += 1
        if inside and count != 1.0:
            ev[n - 1, 1], ev[n - 1, 3] = p, hard
            inside = False
        elif not inside and count == 1.0:  # never at the last position: every event is closed there
            ev[n, 0], ev[n, 2] = p, hard
            n += 1
            inside = True
    return n


@numba.njit(**_JIT)
def _target(t: int, width: int, height: int, targets: np.ndarray, p_start: np.ndarray, p_count: np.ndarray,
            p_box: np.ndarray, c_start: np.ndarray, c_count: np.ndarray, c_box: np.ndarray, c_group: np.ndarray,
            q_start: np.ndarray, q_count: np.ndarray, q_xy: np.ndarray, q_ids: np.ndarray, symmetric: bool,
            delta: float, delta9: float, win: np.ndarray, hard: np.ndarray, items: np.ndarray, pf: np.ndarray,
            ev: np.ndarray, groups: np.ndarray, share: np.ndarray, g_list: np.ndarray, pts: np.ndarray,
            q_list: np.ndarray) -> tuple[bool, int, int]:
    """Trace target ``t`` in its four quadrants, adding what its rows say to ``groups`` and ``pts``.

    Buffers: ``win``/``hard`` [parity, kind, slot, end] hold the windows of the items of the
    current (``par``) and next distance, ``items`` [parity, item] their ``(a, start0, count0,
    start1, count1)``; ``pf`` the pieces of the visited block seen from ``t``; ``ev`` the
    events of ``_sweep``. Per group the ``groups`` flags are (reached, seen, touched, unsure)
    and ``share`` the clear parts; per point the ``pts`` flags are (reached, VISIBLE, BLOCKED).

    Returns:
        ``(ok, groups reached, points reached)``; ``ok`` is False when a buffer was too short
        (the caller then clears what was added, grows the buffers and traces ``t`` again).

    Shapes:
        win, hard [2, 2, R, 2], items [2, width + 2, 5], pf [>= pieces per block, 7],
        ev [>= 2 (R + pieces per block), 4], groups [B, 4], share [B], pts [Q, 3]
    """
    tx, ty = targets[t, 0], targets[t, 1]
    cap, n_g, n_q = win.shape[2], 0, 0
    used = np.zeros(2, np.int64)
    for q in range(4):
        px, py = (q & 1) == 0, (q & 2) == 0
        fx = tx - np.floor(tx) if px else np.ceil(tx) - tx
        fy = ty - np.floor(ty) if py else np.ceil(ty) - ty
        bi = int(np.floor(tx)) if px else int(np.ceil(tx) - 1)
        bj = int(np.floor(ty)) if py else int(np.ceil(ty) - 1)
        si, sj = (1 if px else -1), (1 if py else -1)
        if not (0 <= bi < width and 0 <= bj < height):
            continue
        par, d, n_items = 0, 0, 1
        for kind in range(2):  # every ray reaches the target's own block
            win[0, kind, 0, 0], win[0, kind, 0, 1] = 0.0, 1.0
            hard[0, kind, 0, 0], hard[0, kind, 0, 1] = False, False
        items[0, 0, 0], items[0, 0, 1], items[0, 0, 2], items[0, 0, 3], items[0, 0, 4] = 0, 0, 1, 0, 1
        while n_items:
            nxt, n_new = 1 - par, 0
            used[0], used[1] = 0, 0
            for k in range(n_items):  # by decreasing a, so that a new item's windows come in order
                a, s6, n6 = items[par, k, 0], items[par, k, 1], items[par, k, 2]
                s9, n9 = items[par, k, 3], items[par, k, 4]
                b = d - a
                blk = (bi + si * a) * height + (bj + sj * b)
                # The block's pieces seen from t: x1, y1, lo9, hi9, lo6, hi6, has a 1e-6 part.
                npc = 0
                for r in range(p_start[blk], p_start[blk] + p_count[blk]):
                    x0, y0, x1, y1 = _frame(p_box[r, 0], p_box[r, 1], p_box[r, 2], p_box[r, 3], px, py, tx, ty)
                    if not (x1 > x0 and y1 > y0):
                        continue
                    a0, b0, a1, b1 = _frame(p_box[r, 4], p_box[r, 5], p_box[r, 6], p_box[r, 7], px, py, tx, ty)
                    ok6 = a1 > a0 and b1 > b0  # inside the 1e-9 piece: before a cell whenever that one is
                    pf[npc, 0], pf[npc, 1], pf[npc, 2], pf[npc, 3] = x1, y1, _u(x1, y0), _u(x0, y1)
                    pf[npc, 4], pf[npc, 5] = (_u(a1, b0), _u(a0, b1)) if ok6 else (0.0, 0.0)
                    pf[npc, 6] = 1.0 if ok6 else 0.0
                    npc += 1
                if 2 * (max(n6, n9) + npc) > len(ev):
                    return False, n_g, n_q
                # Cells. Clear: the 1e-9 windows cover the cell's rays, with no hard end and no
                # piece before the cell within delta9 of them; touched: a gap, or a piece's
                # overlap, wider than delta9. Seen: clear and not touched, or the 1e-6 windows
                # minus the pieces before the cell keep more than delta of its rays.
                for c in range(c_start[blk], c_start[blk] + c_count[blk]):
                    x0, y0, x1, y1 = _frame(c_box[c, 0], c_box[c, 1], c_box[c, 2], c_box[c, 3], px, py, tx, ty)
                    if not (x1 > x0 and y1 > y0):
                        continue
                    ulo, uhi = _u(x1, y0), _u(x0, y1)
                    lo_d, hi_d = ulo - delta9, uhi + delta9
                    covered, hard_end = 0.0, False
                    for i in range(s9, s9 + n9):
                        lo, hi = max(win[par, 1, i, 0], ulo), min(win[par, 1, i, 1], uhi)
                        if hi > lo:
                            covered += hi - lo
                        if ((hard[par, 1, i, 0] and lo_d <= win[par, 1, i, 0] <= hi_d)
                                or (hard[par, 1, i, 1] and lo_d <= win[par, 1, i, 1] <= hi_d)):
                            hard_end = True
                    gap = (uhi - ulo) - covered
                    touched, near, shaded = gap > delta9, False, False
                    for j in range(npc):
                        if not (pf[j, 0] <= x0 or pf[j, 1] <= y0):  # only pieces before the cell block it
                            continue
                        if min(pf[j, 3], uhi) - max(pf[j, 2], ulo) > delta9:
                            touched = True
                        if pf[j, 3] >= lo_d and pf[j, 2] <= hi_d:
                            near = True
                        shaded |= pf[j, 6] != 0.0
                    clear = gap <= delta9 and not hard_end and not near and not touched
                    seen = clear  # a part clear of the 1e-9 rectangles sees the target
                    if not seen:
                        m, kept = 0, 0.0
                        for i in range(s6, s6 + n6):
                            lo, hi = max(win[par, 0, i, 0], ulo), min(win[par, 0, i, 1], uhi)
                            if hi > lo:
                                ev[m, 0], ev[m, 1], ev[m, 2] = lo, 1.0, 0.0
                                ev[m + 1, 0], ev[m + 1, 1], ev[m + 1, 2] = hi, -1.0, 0.0
                                m += 2
                        if shaded:
                            for j in range(npc):
                                if pf[j, 6] != 0.0 and (pf[j, 0] <= x0 or pf[j, 1] <= y0):
                                    ev[m, 0], ev[m, 1], ev[m, 2] = pf[j, 4], _BLOCKER, 1.0
                                    ev[m + 1, 0], ev[m + 1, 1], ev[m + 1, 2] = pf[j, 5], -_BLOCKER, 1.0
                                    m += 2
                            for i in range(_sweep(ev, m)):
                                kept += ev[i, 1] - ev[i, 0]
                        else:  # the clipped windows themselves: disjoint, in order
                            for i in range(0, m, 2):
                                kept += ev[i + 1, 0] - ev[i, 0]
                        seen = kept > delta
                    grp = c_group[c]
                    if not groups[grp, 0]:
                        groups[grp, 0] = True
                        g_list[n_g] = grp
                        n_g += 1
                    # A cell on the target's row or column is split between quadrants.
                    parts = ((int(c_box[c, 2] > tx) + int(c_box[c, 0] < tx))
                             * (int(c_box[c, 3] > ty) + int(c_box[c, 1] < ty)))
                    groups[grp, 1] |= seen
                    groups[grp, 2] |= touched
                    groups[grp, 3] |= not clear and not touched
                    share[grp] += 1.0 / parts if clear else 0.0
                # Points. VISIBLE: a window holds the ray delta9 inside (or up to a soft end)
                # and no piece before the point comes within delta9; BLOCKED: no window comes
                # within delta9, or a piece before the point covers the ray delta9 inside.
                for r in range(q_start[blk], q_start[blk] + q_count[blk]):
                    p = q_ids[r]
                    if symmetric and p <= t:  # the pair is asked from its lower end
                        continue
                    x = q_xy[r, 0] - tx if px else tx - q_xy[r, 0]
                    y = q_xy[r, 1] - ty if py else ty - q_xy[r, 1]
                    if not (x >= 0 and y >= 0 and x + y > 0):
                        continue
                    u = y / (x + y)
                    inner, loose, strict, touch = False, False, False, False
                    for i in range(s9, s9 + n9):
                        lo, hi = win[par, 1, i, 0], win[par, 1, i, 1]
                        lo_ok = lo <= u - delta9 or (not hard[par, 1, i, 0] and lo <= u)
                        hi_ok = hi >= u + delta9 or (not hard[par, 1, i, 1] and hi >= u)
                        inner |= lo_ok and hi_ok
                        loose |= lo - delta9 <= u and u <= hi + delta9
                    for j in range(npc):
                        if pf[j, 0] <= x or pf[j, 1] <= y:
                            strict |= pf[j, 2] + delta9 < u and u < pf[j, 3] - delta9
                            touch |= pf[j, 2] - delta9 <= u and u <= pf[j, 3] + delta9
                    if not pts[p, 0]:
                        pts[p, 0] = True
                        q_list[n_q] = p
                        n_q += 1
                    if not loose or strict:
                        pts[p, 2] = True
                    elif inner and not touch:
                        pts[p, 1] = True
                # Pass the windows on: rays leave through the right edge (u below the corner's)
                # to block a + 1, whose bottom edge item a + 1 fed just before, or the top edge.
                xa0, xa1 = max(a - fx, 0.0), (a + 1) - fx
                yb0, yb1 = max(b - fy, 0.0), (b + 1) - fy
                uc, ur, ut = _u(xa1, yb1), _u(xa1, yb0), _u(xa0, yb1)
                if not (n_new and items[nxt, n_new - 1, 0] == a + 1):
                    items[nxt, n_new, 0], items[nxt, n_new, 1], items[nxt, n_new, 2] = a + 1, used[0], 0
                    items[nxt, n_new, 3], items[nxt, n_new, 4] = used[1], 0
                    n_new += 1
                items[nxt, n_new, 0] = a
                n_new += 1
                for kind in range(2):
                    s, n = (s6, n6) if kind == 0 else (s9, n9)
                    m = 0
                    for i in range(s, s + n):
                        lh, hh = hard[par, kind, i, 0], hard[par, kind, i, 1]
                        ev[m, 0], ev[m, 1], ev[m, 2] = win[par, kind, i, 0], 1.0, (1.0 if lh else 0.0)
                        ev[m + 1, 0], ev[m + 1, 1], ev[m + 1, 2] = win[par, kind, i, 1], -1.0, (1.0 if hh else 0.0)
                        m += 2
                    for j in range(npc):
                        if kind == 1 or pf[j, 6] != 0.0:
                            ev[m, 0], ev[m, 1], ev[m, 2] = pf[j, 2 + 2 * (1 - kind)], _BLOCKER, 1.0
                            ev[m + 1, 0], ev[m + 1, 1], ev[m + 1, 2] = pf[j, 3 + 2 * (1 - kind)], -_BLOCKER, 1.0
                            m += 2
                    n_out = _sweep(ev, m)
                    if used[kind] + n_out + 1 > cap:  # a piece across the corner goes to both edges
                        return False, n_g, n_q
                    for side in range(2):
                        e = n_new - 2 + side
                        lo_c, hi_c = (ur, uc) if side == 0 else (uc, ut)
                        if side == 1:
                            items[nxt, e, 1 + 2 * kind] = used[kind]
                        start, top = items[nxt, e, 1 + 2 * kind], used[kind]
                        for i in range(n_out):
                            lo, hi = max(ev[i, 0], lo_c), min(ev[i, 1], hi_c)
                            if not hi > lo:
                                continue
                            # An end keeps its hardness only where clipping left it in place.
                            lh, hh = ev[i, 2] != 0.0 and ev[i, 0] >= lo_c, ev[i, 3] != 0.0 and ev[i, 1] <= hi_c
                            if top > start and not lo > win[nxt, kind, top - 1, 1]:  # edges meet at a corner
                                win[nxt, kind, top - 1, 1], hard[nxt, kind, top - 1, 1] = hi, hh
                            else:
                                win[nxt, kind, top, 0], win[nxt, kind, top, 1] = lo, hi
                                hard[nxt, kind, top, 0], hard[nxt, kind, top, 1] = lh, hh
                                top += 1
                        used[kind] = top
                        items[nxt, e, 2 + 2 * kind] = top - start
            # The next distance: blocks inside the grid that some 1e-6 ray reaches.
            d += 1
            n_items = 0
            for e in range(n_new):
                i, j = bi + si * items[nxt, e, 0], bj + sj * (d - items[nxt, e, 0])
                if items[nxt, e, 2] and 0 <= i < width and 0 <= j < height:
                    for f in range(5):
                        items[nxt, n_items, f] = items[nxt, e, f]
                    n_items += 1
            par = nxt
    return True, n_g, n_q


@numba.njit(**_JIT)
def trace(width: int, height: int, targets: np.ndarray, active: np.ndarray, p_start: np.ndarray,
          p_count: np.ndarray, p_box: np.ndarray, c_start: np.ndarray, c_count: np.ndarray, c_box: np.ndarray,
          c_group: np.ndarray, group_cells: np.ndarray, q_start: np.ndarray, q_count: np.ndarray,
          q_xy: np.ndarray, q_ids: np.ndarray, n_points: int, symmetric: bool, delta: float, delta9: float,
          rows: int) -> tuple[np.ndarray, ...]:
    """Every active target's view through the grid, summed per (cell group, target) and (target, point).

    Per target, the rows of all four quadrants are gathered per group: a pair is kept where some
    cell is seen; it is *whole* where nothing is touched and the clear parts add up to every
    part of every cell of the group, *unsure* where it is neither whole nor touched. Per point,
    VISIBLE where some row says VISIBLE and none BLOCKED, BLOCKED the other way round, else
    AMBIGUOUS (a near-tie, or rows that disagree).

    Args:
        width, height: the grid; block ``(i, j)`` is row ``i * height + j`` of the CSRs.
        targets, active: the points to see from; inactive ones see nothing.
        p_start, p_count, p_box: per block, its pieces ``(box 1e-9, box 1e-6)``.
        c_start, c_count, c_box, c_group: per block, its cells and the group of each.
        group_cells: how many cells each group has.
        q_start, q_count, q_xy, q_ids: per block, the points in the closed block, with ids.
        n_points: ids are below this.
        symmetric: the points are the targets: ask pair ``(t, p)`` only for ``p > t``.
        delta, delta9: the tie tolerances in ``u`` for the 1e-6 and the 1e-9 rectangles.
        rows: the window pools' first size (per parity and kind); they double when short.

    Returns:
        ``group, target, whole, unsure`` per pair, sorted by group then target, and
        ``point_target, point, state`` per (target, point) pair reached.

    Shapes:
        targets [T, 2], active [T], p_box [N, 8], c_box [C, 4], c_group [C], group_cells [B],
        q_xy [Q, 2], q_ids [Q] -> [P] x 4, [S] x 3
    """
    n_groups = len(group_cells)
    max_p = 0
    for g in range(len(p_count)):
        max_p = max(max_p, p_count[g])
    cap = max(rows, 1)
    win, hard = np.empty((2, 2, cap, 2)), np.empty((2, 2, cap, 2), np.bool_)
    ev = np.empty((2 * (cap + max_p), 4))
    items, pf = np.empty((2, width + 2, 5), np.int64), np.empty((max(max_p, 1), 7))
    groups, share, g_list = np.zeros((n_groups, 4), np.bool_), np.zeros(n_groups), np.empty(n_groups, np.int64)
    pts, q_list = np.zeros((max(n_points, 1), 3), np.bool_), np.empty(max(n_points, 1), np.int64)
    pairs, n_pairs = np.empty((1024, 4), np.int64), 0
    seen, n_seen = np.empty((1024, 3), np.int64), 0
    t = 0
    while t < len(targets):
        if not active[t]:
            t += 1
            continue
        ok, n_g, n_q = _target(t, width, height, targets, p_start, p_count, p_box, c_start, c_count, c_box,
                               c_group, q_start, q_count, q_xy, q_ids, symmetric, delta, delta9, win, hard,
                               items, pf, ev, groups, share, g_list, pts, q_list)
        if n_pairs + n_g > len(pairs):
            pairs = np.concatenate((pairs, np.empty((len(pairs) + n_g, 4), np.int64)))
        if n_seen + n_q > len(seen):
            seen = np.concatenate((seen, np.empty((len(seen) + n_q, 3), np.int64)))
        for k in range(n_g):
            grp = g_list[k]
            if ok and groups[grp, 1]:
                whole = not groups[grp, 2] and share[grp] == group_cells[grp]
                pairs[n_pairs, 0], pairs[n_pairs, 1] = grp, t
                pairs[n_pairs, 2] = whole
                pairs[n_pairs, 3] = not groups[grp, 2] and not whole and groups[grp, 3]
                n_pairs += 1
            groups[grp, :] = False
            share[grp] = 0.0
        for k in range(n_q):
            p = q_list[k]
            if ok:
                vis, blk = pts[p, 1], pts[p, 2]
                seen[n_seen, 0], seen[n_seen, 1] = t, p
                seen[n_seen, 2] = VISIBLE if vis and not blk else (BLOCKED if blk and not vis else AMBIGUOUS)
                n_seen += 1
            pts[p, :] = False
        if ok:
            t += 1
        else:  # a buffer was short: what t added is cleared; grow and trace t again
            cap *= 2
            win, hard = np.empty((2, 2, cap, 2)), np.empty((2, 2, cap, 2), np.bool_)
            ev = np.empty((2 * (cap + max_p), 4))
    # Group-major order: a counting sort keeps the targets ascending within a group.
    start = np.zeros(n_groups + 1, np.int64)
    for k in range(n_pairs):
        start[pairs[k, 0] + 1] += 1
    for g in range(n_groups):
        start[g + 1] += start[g]
    group, target = np.empty(n_pairs, np.int64), np.empty(n_pairs, np.int64)
    whole, unsure = np.empty(n_pairs, np.bool_), np.empty(n_pairs, np.bool_)
    for k in range(n_pairs):
        at = start[pairs[k, 0]]
        start[pairs[k, 0]] += 1
        group[at], target[at] = pairs[k, 0], pairs[k, 1]
        whole[at], unsure[at] = pairs[k, 2] != 0, pairs[k, 3] != 0
    return (group, target, whole, unsure, seen[:n_seen, 0].copy(), seen[:n_seen, 1].copy(),
            seen[:n_seen, 2].astype(np.int8))
