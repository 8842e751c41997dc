"""Per-block visibility tables that make the per-step ``SP``/``SD`` query cheap (see ``BlockVisibility``)."""

from __future__ import annotations

import numpy as np
import torch

import sim.paths.geometry as geo
from sim.blocks import BlockGrid
from sim.paths._route_kernel import route as route_kernel
from sim.paths.box_index import BoxIndex
from sim.paths.cells import free_cells, pad_pairs, pieces_per_block, points_per_block, reaching_rects
from sim.paths.ragged import GridCsr, expand_ranges, unique
from sim.paths.trace import AMBIGUOUS, VISIBLE, Traced, trace

NEVER, ALWAYS, MAYBE = 0, 1, 2
_SHADOW_EPS = 1e-6  # shadows are cast by rectangles shrunk this much, so grazing stays visible
_TRACE = 2  # side of the super-blocks that visibility is traced through, in blocks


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

    ``classify`` finds the status of every (block, target) pair by tracing each target's
    visibility through the block grid (``sim.paths.trace``), so its cost follows what the
    targets see; the few pairs it cannot settle within rounding get the exact hull test. It
    keeps the pairs that are not NEVER, sorted by block then target. The rectangle lists of
    MAYBE pairs are found when a goal's rows need them (``ListCache``), with the same kernel
    on the same operands as a dense test, from rectangles bucketed by unit row and column.

    Per goal, a block row keeps only targets that can win the argmin for some point of the
    block: those whose lower bound ``min|b - t| + D_g(t)`` does not exceed the best upper
    bound ``max|b - t| + D_g(t)`` over ALWAYS targets. Rows are ragged (flat arrays plus
    offsets), so a query costs what its own row holds, not the longest row.
    """

    def __init__(self, width: int, height: int, obstacles: np.ndarray, radius: float) -> None:
        self.width, self.height = width, height
        self.obstacles, self.radius = obstacles, radius
        # The free blocks and their numbering are the block network's (the GRNN's and the rules').
        self.grid = BlockGrid.build(width, height, obstacles)
        ij = self.grid.coords
        squares = np.concatenate([ij, ij + 1], axis=1).astype(np.float64)
        self.rects = geo.config_rects(obstacles, width, height, radius)
        every = np.concatenate([self.rects, geo.inflate(geo.wall_rects(width, height), radius)])
        # Rectangles reaching into a block: the only ones its points can be inside of.
        blk, rect = reaching_rects(squares, every, self.grid.index)
        self.block_rects = pad_pairs(blk, rect, self.grid.count, geo.inflate(every, -geo.EPS))
        self.cell_block, self.cells = free_cells(squares, every, blk, rect)
        count = np.bincount(self.cell_block, minlength=self.grid.count)
        self.cell_start, self.cell_count = np.cumsum(count) - count, count
        # Tracing runs on super-blocks of _TRACE x _TRACE blocks: coordinates scaled by a power
        # of two are exact, and ``u`` does not change with scale.
        self._tw, self._th = -(-width // _TRACE), -(-height // _TRACE)
        ij = ij[self.cell_block] // _TRACE
        self._cells = GridCsr.build(self._tw * self._th, ij[:, 0] * self._th + ij[:, 1],
                                    self.cells / _TRACE, self.cell_block)
        self.shrunk = geo.inflate(self.rects, -geo.EPS)
        self._pieces = pieces_per_block(self.shrunk / _TRACE, geo.inflate(self.rects, -_SHADOW_EPS) / _TRACE,
                                        self._tw, self._th)
        self._index = BoxIndex(self.shrunk)
        self._raw_index = BoxIndex(self.rects)

    def classify(self, targets: np.ndarray, points: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The status of every (free block, target) pair that is not NEVER.

        Args:
            targets: points (vertices or goals); non-free ones are NEVER everywhere.
            points: also decide which targets see which of these points (``visible``
                below): ``targets`` itself gives ``geometry.mutual_visibility(targets,
                rects)``; other points, ``geometry.visible(target, point, rects)`` per pair.

        Returns:
            ``block``, ``target`` [P] (sorted by block, then target) and ``always`` [P]
            (ALWAYS, else MAYBE); with ``points``, ``visible`` [T, N] bool.
        """
        free_t = self.is_free(targets)
        symmetric = points is targets
        pts = None if points is None else points_per_block(points / _TRACE, self._tw, self._th)
        tr = trace(self._tw, self._th, targets / _TRACE, free_t, self._pieces, self._cells, self.cell_count,
                   pts, symmetric)
        always = tr.whole.copy()
        unsure = np.flatnonzero(tr.unsure)
        if len(unsure):
            always[unsure] = self.hull_rects(tr.group[unsure], tr.target[unsure], targets)[0] == 0
        out = {"block": tr.group, "target": tr.target, "always": always}
        if points is not None:
            out["visible"] = self._mutual(targets, tr) if symmetric else self._seen(targets, points, tr)
        return out

    def _seen(self, targets: np.ndarray, points: np.ndarray, tr: Traced) -> np.ndarray:
        """``geometry.visible(targets[:, None], points[None], rects)`` from the traced states."""
        n_p = len(points)
        t, p = tr.point_target, tr.point
        seen = tr.point_state == VISIBLE
        ask = np.flatnonzero(tr.point_state == AMBIGUOUS)
        if len(ask):
            seen[ask] = ~self._segments_hit(targets[t[ask]], points[p[ask]])
        out = np.zeros((len(targets), n_p), dtype=bool)
        out[t[seen], p[seen]] = True
        # The trace skips a point at its target: a zero-length segment, clear unless inside.
        out |= (targets[:, None] == points[None]).all(-1) & ~self._inside(targets)[:, None]
        return out

    def is_free(self, points: np.ndarray) -> np.ndarray:
        """``geometry.points_free(points, rects, ...)``, testing only rectangles whose box holds the point.

        Shapes: points [N, 2] -> [N]
        """
        inside_map = geo.points_free(points, np.zeros((0, 4)), self.width, self.height, self.radius)
        return inside_map & ~self._inside(points)

    def _mutual(self, points: np.ndarray, tr: Traced) -> np.ndarray:
        """``geometry.mutual_visibility(points, rects)`` from the traced states, ties by the kernel."""
        n = len(points)
        i, j = tr.point_target, tr.point  # each pair once, from its lower end
        seen = tr.point_state == VISIBLE
        ask = np.flatnonzero(tr.point_state == AMBIGUOUS)  # ties, or two quadrants that disagree
        if len(ask):
            seen[ask] = ~self._segments_hit(points[i[ask]], points[j[ask]])
        out = np.zeros((n, n), dtype=bool)
        i, j = i[seen], j[seen]
        out[i, j] = out[j, i] = True  # both ways by scatter: cheaper than ``out |= out.T``
        # A zero-length segment is clear unless its point is inside a rectangle (as the kernel says).
        out[np.arange(n), np.arange(n)] = ~self._inside(points)
        return out

    def _inside(self, points: np.ndarray) -> np.ndarray:
        """``geometry.point_in_rect(points[:, None], rects).any(-1)`` on bbox candidates. Shapes: [N, 2] -> [N]."""
        qi, r = self._raw_index.query(np.concatenate([points, points], axis=1))
        inside = np.zeros(len(points), dtype=bool)
        inside[qi[geo.point_in_rect(points[qi], self.rects[r], geo.EPS)]] = True
        return inside

    def _segments_hit(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Whether each segment enters a rectangle, by ``segment_hits_rect`` on bbox candidates."""
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        qi, r = self._raw_index.query(np.concatenate([lo, hi], axis=1))
        rc = self.rects[r]
        ok = (lo[qi] < rc[:, 2:]).all(-1) & (rc[:, :2] < hi[qi]).all(-1)
        qi, r = qi[ok], r[ok]
        hit = np.zeros(len(p), dtype=bool)
        hit[qi[geo.segment_hits_rect(p[qi], q[qi], self.rects[r])]] = True
        return hit

    def hull_rects(self, blocks: np.ndarray, target: np.ndarray,
                   targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rectangles meeting some cell's hull with the target, per (block, target) pair.

        Returns:
            ``count`` [P] and the flat rectangle indices, ascending within each pair.
        """
        n_r = max(1, len(self.rects))
        own, c = expand_ranges(self.cell_start[blocks], self.cell_count[blocks])
        tg = targets[target[own]]
        lo, hi = np.minimum(self.cells[c, :2], tg), np.maximum(self.cells[c, 2:], tg)
        qi, r = self._index.query(np.concatenate([lo, hi], axis=1))
        s = self.shrunk[r]
        # Bounding boxes first; the exact hull test runs only on the survivors.
        ok = ((lo[qi, 0] <= s[:, 2]) & (s[:, 0] <= hi[qi, 0]) & (lo[qi, 1] <= s[:, 3]) & (s[:, 1] <= hi[qi, 1]))
        qi, r = qi[ok], r[ok]
        hit = geo.cone_hits_rect(self.cells[c[qi]], tg[qi], self.shrunk[r])
        key = unique(own[qi[hit]] * n_r + r[hit])
        return np.bincount(key // n_r, minlength=len(blocks)), key % n_r

    def rows(self, goal: np.ndarray, goal_dist: np.ndarray, vertices: np.ndarray,
             goal_class: dict[str, np.ndarray], k: int, vertex_class: dict[str, np.ndarray],
             vertex_lists: "ListCache") -> dict[str, np.ndarray]:
        """The pruned, ragged target rows of every block for one goal.

        Args:
            goal: the goal position.
            goal_dist: ``D_g(v)`` for every vertex.
            vertices: graph vertices.
            goal_class: ``classify`` output for a batch of goals; target ``k`` is this goal.
            k: index of this goal in ``goal_class``.
            vertex_class: ``classify(vertices)``.
            vertex_lists: the rectangle lists of ``vertex_class``'s pairs.

        Returns:
            ``length`` [B] entries per block; per entry ``target`` (0 is the goal, ``1 + v``
            vertex ``v``; the goal first, then by lower bound) and ``n_rects``; ``rects``
            the flat rectangle indices of all entries in order.
        """
        n_b = self.grid.count
        mine = np.flatnonzero(goal_class["target"] == k)
        n_g = len(mine)
        vb, vt = vertex_class["block"], vertex_class["target"]
        if "gap" not in vertex_class:  # what does not depend on the goal, once per graph
            vertex_class["gap"], vertex_class["far"] = self._bounds(vb, vertices[vt])
            vertex_class["runs"] = np.flatnonzero(np.append(True, vb[1:] != vb[:-1])[:len(vb)])
        gb = goal_class["block"][mine]
        g_gap, g_far = self._bounds(gb, np.broadcast_to(goal, (n_g, 2)))
        block = np.concatenate([gb, vb])
        target = np.concatenate([np.zeros(n_g, np.int64), vt + 1])
        always = np.concatenate([goal_class["always"][mine], vertex_class["always"]])
        base_v = goal_dist[vt]
        base = np.concatenate([np.zeros(n_g), base_v])  # a non-free goal has no pairs
        lower = np.concatenate([g_gap, vertex_class["gap"] + base_v])
        ok = np.isfinite(base)
        # Best upper bound per block over ALWAYS targets: runs of the block-sorted vertex pairs.
        best = np.full(n_b, np.inf)
        runs = vertex_class["runs"]
        if len(runs):
            upper = np.where(vertex_class["always"] & np.isfinite(base_v), vertex_class["far"] + base_v, np.inf)
            best[vb[runs]] = np.minimum.reduceat(upper, runs)
        sure = goal_class["always"][mine]
        best[gb[sure]] = np.minimum(best[gb[sure]], g_far[sure])
        keep = np.flatnonzero(ok & (lower <= best[block] + 1e-9))
        key = np.where(target[keep] == 0, -1.0, lower[keep])
        keep = keep[np.lexsort((target[keep], key, block[keep]))]
        # Rectangle lists: the goal's pairs from the hull test, the vertices' from the cache.
        count = np.zeros(len(keep), np.int64)
        start = np.zeros(len(keep), np.int64)
        maybe = ~always[keep]
        v_at = np.flatnonzero(maybe & (keep >= n_g))
        count[v_at], start[v_at] = vertex_lists.get(keep[v_at] - n_g)  # may grow the pool
        g_at = np.flatnonzero(maybe & (keep < n_g))
        g_count, g_rects = self.hull_rects(block[keep[g_at]], np.zeros(len(g_at), np.int64), goal[None])
        count[g_at], start[g_at] = g_count, np.cumsum(g_count) - g_count + len(vertex_lists.pool)
        pool = np.concatenate([vertex_lists.pool, g_rects])
        return {"length": np.bincount(block[keep], minlength=n_b), "target": target[keep],
                "n_rects": count, "rects": pool[expand_ranges(start, count)[1]]}

    def pack(self, rows: list[dict[str, np.ndarray]], goals: np.ndarray,
             goal_dist: np.ndarray, vertices: np.ndarray) -> dict[str, np.ndarray]:
        """Concatenate every goal's rows (row ``g * B + b``) into the tables ``query`` reads.

        The tables are contiguous int64 / float64 numpy arrays, the layout the compiled
        kernel (``sim.paths._route_kernel``) is specialised for; ``goals``, ``vertices``,
        ``goal_dist`` and ``rects`` serve the exact fallback for points off the free blocks.

        Shapes:
            goals [G, 2], goal_dist [G, V], vertices [V, 2] -> flat tables: entries E,
            rectangle tests F; ``row_start`` [G * B], ``entry_xy`` [E, 2], ``test_rect`` [F, 4], ...
        """
        cat = lambda name: np.concatenate([r[name] for r in rows])  # noqa: E731
        length, target, n_rects = cat("length"), cat("target"), cat("n_rects")
        goal_of = np.repeat(np.arange(len(rows)), [len(r["target"]) for r in rows])
        v = np.maximum(target - 1, 0)
        xy = np.where((target == 0)[:, None], goals[goal_of], vertices[v] if len(vertices) else 0.0)
        base = np.where(target == 0, 0.0, goal_dist[goal_of, v] if len(vertices) else np.inf)
        ints = lambda a: np.ascontiguousarray(a, dtype=np.int64)  # noqa: E731
        floats = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
        return {
            "block_index": ints(self.grid.index.flatten()), "block_rects": floats(self.block_rects),
            "row_start": ints(np.cumsum(length) - length), "row_length": ints(length),
            "entry_xy": floats(xy.reshape(-1, 2)), "entry_base": floats(base),
            "entry_test_start": ints(np.cumsum(n_rects) - n_rects), "entry_tests": ints(n_rects),
            "test_rect": floats(geo.inflate(self.rects, -geo.EPS)[cat("rects")].reshape(-1, 4)),
            "goals": floats(goals), "vertices": floats(vertices.reshape(-1, 2)),
            "goal_dist": floats(goal_dist), "rects": floats(self.rects),
        }

    def query(self, t: dict[str, np.ndarray], x: torch.Tensor,
              gid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``SD`` and waypoint from the block rows; NaN ``SD`` marks free points outside free blocks.

        Args:
            t: the tables of ``pack``.
            x: query points (float64).
            gid: goal ids (int64), already checked to be in range.

        Returns:
            ``(sd, waypoint)`` as ``sim.paths._route_kernel.route`` gives them, as tensors.

        Shapes: x [N, 2], gid [N] -> [N], [N, 2]
        """
        sd, wp = route_kernel(x.contiguous().numpy(), gid.contiguous().numpy(), self.width, self.height,
                              float(self.radius), t["rects"], geo.EPS, t["block_index"], t["block_rects"],
                              t["row_start"], t["row_length"], t["entry_xy"], t["entry_base"],
                              t["entry_test_start"], t["entry_tests"], t["test_rect"])
        return torch.from_numpy(sd), torch.from_numpy(wp)

    def _bounds(self, blocks: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest and farthest distance from each block's square to a point. Shapes: [n], [n, 2] -> 2 x [n]."""
        lo = self.grid.coords[blocks].astype(np.float64)
        gap = np.maximum(np.maximum(lo - points, points - lo - 1.0), 0.0)
        far = np.maximum(np.abs(points - lo), np.abs(points - lo - 1.0))
        return np.linalg.norm(gap, axis=-1), np.linalg.norm(far, axis=-1)


class ListCache:
    """The rectangle lists of a classification's pairs, found on first use and kept."""

    def __init__(self, blocks: BlockVisibility, classes: dict[str, np.ndarray], targets: np.ndarray) -> None:
        self.blocks, self.classes, self.targets = blocks, classes, targets
        self.count = np.full(len(classes["block"]), -1, dtype=np.int64)
        self.start = np.zeros(len(classes["block"]), dtype=np.int64)
        self.pool = np.zeros(0, dtype=np.int64)

    def get(self, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``count`` and ``start`` (into ``pool``) of each pair's list. Shapes: [n] -> [n], [n]."""
        new = unique(pairs[self.count[pairs] < 0])
        if len(new):
            count, rects = self.blocks.hull_rects(self.classes["block"][new], self.classes["target"][new],
                                                  self.targets)
            self.count[new] = count
            self.start[new] = np.cumsum(count) - count + len(self.pool)
            self.pool = np.concatenate([self.pool, rects])
        return self.count[pairs], self.start[pairs]
