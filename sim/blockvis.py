"""Per-block visibility tables that make the per-step ``SP``/``SD`` query cheap (see ``BlockVisibility``)."""

from __future__ import annotations

import numpy as np
import shapely
import torch

from sim import geometry as geo

NEVER, ALWAYS, MAYBE = 0, 1, 2
_SHADOW_EPS = 1e-6  # shadows are cast by rectangles shrunk this much, so grazing stays visible


class BlockVisibility:
    """Per free block, which targets are visible from its free points, precomputed.

    A block's free part is cut into a few axis-aligned *cells*. For a cell ``Q`` and a target
    ``t`` (a vertex or a goal), every segment from ``Q`` to ``t`` lies in the hull of ``Q`` and
    ``t``, so only rectangles meeting that hull can block one (``geometry.cone_hits_rect``,
    against rectangles shrunk by ``EPS`` exactly as the exact kernel tests them). Per block:

    - ALWAYS: no cell's hull meets a rectangle: every segment to ``t`` is clear;
    - NEVER: the free part lies inside the union of the shadows that the rectangles, shrunk
      by ``_SHADOW_EPS``, cast from ``t``: every segment enters an interior;
    - MAYBE: otherwise, with the rectangles meeting some hull as the only ones to test.

    Per goal, a block row keeps only targets that can win the argmin for some point of the
    block: those whose lower bound ``min|b - t| + D_g(t)`` does not exceed the best upper
    bound ``max|b - t| + D_g(t)`` over ALWAYS targets. Rows are ragged (flat arrays plus
    offsets), so a query costs what its own row holds, not the longest row.
    """

    def __init__(self, width: int, height: int, obstacles: np.ndarray, radius: float) -> None:
        self.width, self.height = width, height
        self.obstacles, self.radius = obstacles, radius
        occupied = np.zeros((width, height), dtype=bool)
        for x0, y0, x1, y1 in obstacles.astype(np.int64):
            occupied[x0:x1, y0:y1] = True
        self.ij = np.argwhere(~occupied)
        self.lut = np.full(width * height, -1, dtype=np.int64)
        self.lut[self.ij[:, 0] * height + self.ij[:, 1]] = np.arange(len(self.ij))
        squares = np.concatenate([self.ij, self.ij + 1], axis=1).astype(np.float64)
        self.rects = geo.config_rects(obstacles, width, height, radius)
        every = np.concatenate([self.rects, geo.inflate(geo.wall_rects(width, height), radius)])
        # Rectangles reaching into a block: the only ones its points can be inside of.
        near = ((every[None, :, :2] + geo.EPS < squares[:, None, 2:])
                & (every[None, :, 2:] - geo.EPS > squares[:, None, :2])).all(-1)
        self.block_rects = _pad_rows(near, geo.inflate(every, -geo.EPS))
        self.free = shapely.difference(shapely.box(*squares.T), shapely.union_all(shapely.box(*every.T)))
        cells = [(b, c) for b in range(len(self.ij)) for c in _free_cells(squares[b], every[near[b]])]
        self.cell_block = np.array([b for b, _ in cells], dtype=np.int64)
        self.cells = np.array([c for _, c in cells], dtype=np.float64).reshape(-1, 4)

    def classify(self, targets: np.ndarray) -> dict[str, np.ndarray]:
        """Classify every (free block, target) pair.

        Args:
            targets: points (vertices or goals); non-free ones are NEVER everywhere.

        Returns:
            ``status`` [B, T] (NEVER/ALWAYS/MAYBE) and, for MAYBE pairs ``p = b * T + t``,
            the rectangles to test: ``rect[start[p]:start[p] + count[p]]``.
        """
        n_b, n_t, n_r = len(self.ij), len(targets), len(self.rects)
        shrunk = geo.inflate(self.rects, -geo.EPS)
        empty = shapely.is_empty(self.free)
        free_t = geo.points_free(targets, self.rects, self.width, self.height, self.radius)
        # NEVER pairs first: they need no rectangle lists, and they are most pairs. A block
        # inside the shadows of the rectangles shrunk by _SHADOW_EPS always has a rectangle
        # (shrunk by the smaller EPS) meeting its hull, so it is never ALWAYS either.
        never = empty[:, None] | ~free_t[None]
        if n_r:
            corners = geo.inflate(self.rects, -_SHADOW_EPS)[:, [0, 1, 0, 3, 2, 1, 2, 3]].reshape(-1, 4, 2)
            reach = 2.0 * (self.width + self.height)
            blocks = np.flatnonzero(~empty)
            span = np.array([[0.0, 0.0], [self.width, 0.0], [0.0, self.height], [self.width, self.height]])
            for t in np.flatnonzero(free_t):
                shadow = _shadow(corners, targets[t], reach, np.linalg.norm(span - targets[t], axis=-1).max())
                never[blocks[shapely.covers(shadow, self.free[blocks])], t] = True
        # Rectangles meeting some cell's hull, for the other pairs only.
        c_all, t_all = np.nonzero(~never[self.cell_block])
        found = []
        step = max(1, (1 << 22) // max(1, n_r))
        for s in range(0, len(c_all), step):
            cc, tt = c_all[s:s + step], t_all[s:s + step]
            tg = targets[tt]
            lo = np.minimum(self.cells[cc, :2], tg)[:, None]
            hi = np.maximum(self.cells[cc, 2:], tg)[:, None]
            # Bounding boxes first; the exact hull test runs only on the survivors.
            k, r = np.nonzero((lo[..., 0] <= shrunk[:, 2]) & (shrunk[:, 0] <= hi[..., 0])
                              & (lo[..., 1] <= shrunk[:, 3]) & (shrunk[:, 1] <= hi[..., 1]))
            c, t = cc[k], tt[k]
            hit = geo.cone_hits_rect(self.cells[c], targets[t], shrunk[r])
            found.append(np.unique((self.cell_block[c[hit]] * n_t + t[hit]) * n_r + r[hit]))
        key = np.unique(np.concatenate(found)) if found else np.zeros(0, np.int64)
        pair, rect = key // max(1, n_r), key % max(1, n_r)
        status = np.full(n_b * n_t, ALWAYS, dtype=np.int8)
        status[pair] = MAYBE
        status = status.reshape(n_b, n_t)
        status[never] = NEVER
        keep = status.reshape(-1)[pair] == MAYBE
        count = np.bincount(pair[keep], minlength=n_b * n_t)
        return {"status": status, "start": np.cumsum(count) - count, "count": count, "rect": rect[keep]}

    def rows(self, goal: np.ndarray, goal_dist: np.ndarray, vertices: np.ndarray,
             goal_class: dict[str, np.ndarray], k: int,
             vertex_class: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The pruned, ragged target rows of every block for one goal.

        Args:
            goal: the goal position.
            goal_dist: ``D_g(v)`` for every vertex.
            vertices: graph vertices.
            goal_class: ``classify`` output for a batch of goals; target ``k`` is this goal.
            k: index of this goal in ``goal_class``.
            vertex_class: ``classify(vertices)``.

        Returns:
            ``length`` [B] entries per block; per entry ``target`` (0 is the goal, ``1 + v``
            vertex ``v``; the goal first, then by lower bound) and ``n_rects``; ``rects``
            the flat rectangle indices of all entries in order.
        """
        n_v = len(vertices)
        points = np.concatenate([goal[None], vertices])
        base = np.concatenate([[0.0], goal_dist])  # a non-free goal is NEVER in its status
        status = np.concatenate([goal_class["status"][:, k:k + 1], vertex_class["status"]], axis=1)
        lo = self.ij[:, None].astype(np.float64)
        gap = np.maximum(np.maximum(lo - points[None], points[None] - lo - 1.0), 0.0)
        far = np.maximum(np.abs(points[None] - lo), np.abs(points[None] - lo - 1.0))
        lower = np.linalg.norm(gap, axis=-1) + base
        ok = (status != NEVER) & np.isfinite(base)
        best = np.where(ok & (status == ALWAYS), np.linalg.norm(far, axis=-1) + base, np.inf).min(1)
        keep = ok & (lower <= best[:, None] + 1e-9)
        key = np.where(keep, lower, np.inf)
        key[:, 0] = np.where(keep[:, 0], -1.0, np.inf)
        order = np.argsort(key, axis=1, kind="stable")
        kept = np.take_along_axis(keep, order, 1)
        b, slot = np.nonzero(kept)
        target = order[b, slot]
        # Candidate ranges: the goal's from its own classification, vertices' from theirs.
        n_g = goal_class["status"].shape[1]
        is_goal = target == 0
        g_pair = b * n_g + k
        v_pair = np.where(is_goal, 0, b * n_v + target - 1)  # any valid index for the goal
        v_count, v_start = (np.append(vertex_class[n], 0) for n in ("count", "start"))
        count = np.where(is_goal, goal_class["count"][g_pair], v_count[v_pair])
        start = np.where(is_goal, goal_class["start"][g_pair] + len(vertex_class["rect"]),
                         v_start[v_pair])
        pool = np.concatenate([vertex_class["rect"], goal_class["rect"]])
        return {"length": kept.sum(1), "target": target, "n_rects": count,
                "rects": pool[_ranges(start, count)]}

    def pack(self, rows: list[dict[str, np.ndarray]], goals: np.ndarray,
             goal_dist: np.ndarray, vertices: np.ndarray) -> dict[str, torch.Tensor]:
        """Concatenate every goal's rows (row ``g * B + b``) into the tensors ``query`` reads.

        Shapes:
            goals [G, 2], goal_dist [G, V], vertices [V, 2] -> flat tensors: entries E,
            rectangle tests F; ``entry_xy`` [E, 2], ``test_rect`` [F, 4], ...
        """
        cat = lambda name: np.concatenate([r[name] for r in rows])  # noqa: E731
        length, target, n_rects = cat("length"), cat("target"), cat("n_rects")
        goal_of = np.repeat(np.arange(len(rows)), [len(r["target"]) for r in rows])
        v = np.maximum(target - 1, 0)
        xy = np.where((target == 0)[:, None], goals[goal_of], vertices[v] if len(vertices) else 0.0)
        base = np.where(target == 0, 0.0, goal_dist[goal_of, v] if len(vertices) else np.inf)
        as_t = lambda a: torch.as_tensor(np.ascontiguousarray(a))  # noqa: E731
        return {
            "n_blocks": torch.tensor(len(self.ij)), "lut": as_t(self.lut),
            "block_rects": as_t(self.block_rects),
            "row_start": as_t(np.cumsum(length) - length), "row_length": as_t(length),
            "entry_xy": as_t(xy), "entry_base": as_t(base),
            "entry_test_start": as_t(np.cumsum(n_rects) - n_rects), "entry_tests": as_t(n_rects),
            "test_rect": as_t(geo.inflate(self.rects, -geo.EPS)[cat("rects")].reshape(-1, 4)),
            "goals": as_t(goals), "vertices": as_t(vertices), "goal_dist": as_t(goal_dist),
            "rects": as_t(self.rects),
        }

    def query(self, t: dict[str, torch.Tensor], x: torch.Tensor,
              gid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``SD`` and waypoint from the block rows; NaN ``SD`` marks points outside free blocks.

        Shapes: x [N, 2], gid [N] -> [N], [N, 2]
        """
        n = len(x)
        ij = torch.floor(x)
        inside = ((ij >= 0) & (ij < torch.tensor([self.width, self.height], dtype=x.dtype))).all(-1)
        cell = torch.where(inside, ij[:, 0] * self.height + ij[:, 1], 0.0).long()
        blk = torch.where(inside, t["lut"][cell], -1)
        b = blk.clamp(min=0)
        free = ~geo.point_in_rect(x[:, None], t["block_rects"][b], 0.0).any(-1)
        row = gid * int(t["n_blocks"]) + b
        owner, entry = _expand(t["row_start"][row], t["row_length"][row])
        xy = t["entry_xy"][entry]
        x_e = x[owner]
        test_of, test = _expand(t["entry_test_start"][entry], t["entry_tests"][entry])
        hit = geo.segment_hits_rect(x_e[test_of], xy[test_of], t["test_rect"][test], 0.0)
        blocked = torch.zeros(len(entry), dtype=torch.bool).index_fill_(0, test_of[hit], True)
        dist = torch.linalg.vector_norm(xy - x_e, dim=-1)
        cost = torch.where(blocked, torch.inf, dist + t["entry_base"][entry])
        inf = torch.full((n,), torch.inf, dtype=x.dtype)
        sd = inf.scatter_reduce(0, owner, cost, "amin")
        # Waypoint: the first entry reaching the best cost, skipping entries at x itself.
        pick = torch.where(dist > 0, cost, torch.inf)
        best = inf.scatter_reduce(0, owner, pick, "amin")
        index = torch.arange(len(entry))
        first = torch.where(pick == best[owner], index, len(entry))
        win = torch.full((n,), len(entry)).scatter_reduce(0, owner, first, "amin")
        wp = torch.cat([xy, x.new_zeros(1, 2)])[win]
        ok = free & torch.isfinite(sd) & (sd > 0) & (win < len(entry))
        sd = torch.where(free, sd, torch.inf)
        return torch.where(blk >= 0, sd, torch.nan), torch.where(ok[:, None], wp, x)


def _shadow(corners: np.ndarray, target: np.ndarray, reach: float, radius: float, near: int = 24):
    """The union of the shadows the rectangles (given by ``corners``) cast from ``target``.

    A shadow is the hull of a rectangle's corners and of those corners pushed ``reach``
    away from the target. Only its part within ``radius`` of the target (the map) matters,
    so a shadow whose in-map part lies inside the union of the ``near`` closest ones is
    left out: the union over the map is the same set, found with far fewer polygons. The
    test uses each shadow cut at a reach that still contains that part (its far edges are
    at least ``reach' * cos(angle / 2)`` from the target, ``angle`` the one it subtends).

    Shapes: corners [R, 4, 2], target [2] -> prepared polygon
    """
    away = corners - target
    unit = away / np.linalg.norm(away, axis=-1, keepdims=True)
    hulls = shapely.convex_hull(shapely.linestrings(np.concatenate([corners, corners + unit * reach], axis=1)))
    if len(corners) <= near:
        shadow = shapely.union_all(hulls)
        shapely.prepare(shadow)
        return shadow
    lo, hi = corners[:, 0], corners[:, 3]
    gap = np.maximum(np.maximum(lo - target, target - hi), 0.0)
    order = np.argsort((gap ** 2).sum(-1), kind="stable")
    head, rest = order[:near], order[near:]
    union = shapely.union_all(hulls[head])
    shapely.prepare(union)
    cos = np.einsum("rid,rjd->rij", unit[rest], unit[rest]).min((1, 2))
    half = np.sqrt(np.clip((1.0 + cos) / 2.0, 0.0, 1.0))
    cut = np.minimum(reach, 1.01 * radius / np.maximum(half, 1e-12) + 1.0)
    probe = shapely.convex_hull(shapely.linestrings(
        np.concatenate([corners[rest], corners[rest] + unit[rest] * cut[:, None, None]], axis=1)))
    hidden = shapely.covers(union, probe)
    shadow = shapely.union_all(np.concatenate([[union], hulls[rest[~hidden]]]))
    shapely.prepare(shadow)
    return shadow


def _expand(start: torch.Tensor, length: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Flatten ragged ranges: for range ``i`` emit ``(i, start[i] + k)`` for ``k < length[i]``.

    Shapes: start [n], length [n] -> owner [S], index [S] with S = length.sum()
    """
    owner = torch.repeat_interleave(torch.arange(len(start)), length)
    offset = torch.cumsum(length, 0) - length
    return owner, (start - offset)[owner] + torch.arange(len(owner))


def _ranges(start: np.ndarray, count: np.ndarray) -> np.ndarray:
    """numpy twin of ``_expand`` without the owner: ``concat(arange(s, s + c))``. Shapes: [n] -> [S]."""
    offset = np.cumsum(count) - count
    return np.repeat(start - offset, count) + np.arange(count.sum())


def _free_cells(square: np.ndarray, rects: np.ndarray) -> list[tuple[float, float, float, float]]:
    """Cut a block's free part (square minus rectangles) into axis-aligned cells.

    Cuts run along every rectangle edge inside the square; free grid cells in a column are
    merged, which leaves one cell for a plain block and at most a few at corners.

    Shapes: square [4], rects [R, 4] -> list of (x0, y0, x1, y1)
    """
    def cuts(lo: float, hi: float, edges: np.ndarray) -> np.ndarray:
        return np.array(sorted({lo, hi, *edges[(edges > lo) & (edges < hi)].tolist()}))

    xs = cuts(square[0], square[2], rects[:, [0, 2]].ravel())
    ys = cuts(square[1], square[3], rects[:, [1, 3]].ravel())
    cells = []
    for x0, x1 in zip(xs[:-1], xs[1:]):
        mid = np.stack([np.full(len(ys) - 1, (x0 + x1) / 2), (ys[:-1] + ys[1:]) / 2], -1)
        free = ~geo.point_in_rect(mid[:, None], rects, 0.0).any(-1) if len(rects) else np.ones(len(mid), bool)
        for y0_i in np.flatnonzero(free & ~np.concatenate([[False], free[:-1]])):
            y1_i = y0_i
            while y1_i + 1 < len(free) and free[y1_i + 1]:
                y1_i += 1
            cells.append((x0, ys[y0_i], x1, ys[y1_i + 1]))
    return cells


def _pad_rows(mask: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Gather ``values[j]`` for every True ``mask[i, j]`` into rows padded with ``EMPTY_RECT``.

    Shapes: mask [B, R], values [R, 4] -> [B, M, 4]
    """
    width = max(1, mask.sum(1).max(initial=0))
    order = np.argsort(~mask, axis=1, kind="stable")[:, :width]
    taken = np.take_along_axis(mask, order, 1)
    return np.where(taken[..., None], values[order], np.array(geo.EMPTY_RECT))
