"""Shortest paths for disc agents among axis-aligned rectangles: ``SD`` and ``SP`` (DESIGN §4).

Definitions (fixed here; every other module relies on them):

- *Configuration-space obstacles*: each obstacle inflated by the radius ``r`` on every side,
  square corners (the corner ``(x0, y0)`` moves to ``(x0 - r, y0 - r)``). Free configuration
  space is ``[r, W - r] x [r, H - r]`` minus the open interiors of the inflated rectangles.
  A point on an inflated edge is free and a segment along one is clear; interiors are tested
  shrunk by ``sim.geometry.EPS`` (1e-9) so grazing counts as visible. Zero-width gaps are
  closed: where two inflated rectangles share an edge, or one is flush with the shrunk
  boundary (e.g. radius 0 and an obstacle touching the wall), a thin *seam* rectangle covers
  the shared edge (``geometry.seams``); only exact corner-to-corner contact stays passable.
- *Graph vertices*: inflated corners lying in free space (corners strictly inside another
  inflated rectangle or outside the shrunk map are dropped). Edges join mutually visible
  vertices, weighted by Euclidean length.
- ``SD(x, g)``: the shortest collision-free distance; ``inf`` when ``x`` or ``g`` is not free
  or no path exists; the straight segment when ``g`` is visible from ``x``.
- ``SP(x, g, v_max)``: the unit direction to the next waypoint (``g`` if visible, else the
  vertex ``v`` visible from ``x`` minimising ``|x - v| + D_g(v)``) times
  ``min(v_max, SD(x, g))``: agents slow down only near the goal, not at corners. Zero when
  ``SD`` is 0 or inf.

The per-step hot path (``sd``/``sp``) avoids the dense agents x targets x rectangles test.
Per free block ``b`` and goal ``g`` it keeps a short list of targets (``g`` itself and the
vertices) that can be the argmin for some point of ``b`` (see ``BlockVisibility``); each comes
with the few rectangles its segment can hit, so a query gathers its block's row and clips
against those only. Points outside free blocks fall back to the exact dense test.
"""

from __future__ import annotations

import numpy as np
import shapely
import torch
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from sim import geometry as geo

_CHUNK = 1 << 21  # elements per dense intermediate in `distance`; keeps memory ~16 MiB
NEVER, ALWAYS, MAYBE = 0, 1, 2
_SHADOW_EPS = 1e-6  # shadows are cast by rectangles shrunk this much, so grazing stays visible


class VisibilityGraph:
    """Visibility graph of one map for one agent radius, with cached per-goal distances.

    Build with ``VisibilityGraph.build``; register goals with ``add_goals`` (ids are stable),
    then call ``sd``/``sp`` every step. ``distance`` answers arbitrary pairs exactly.
    """

    def __init__(self, width: int, height: int, obstacles: np.ndarray, radius: float) -> None:
        self.width, self.height, self.radius = int(width), int(height), float(radius)
        self.obstacles = obstacles
        self.rects = geo.config_rects(obstacles, self.width, self.height, self.radius)
        corners = geo.inflate(obstacles, self.radius)[:, [0, 1, 0, 3, 2, 1, 2, 3]].reshape(-1, 2)
        keep = geo.points_free(corners, self.rects, self.width, self.height, self.radius)
        self.vertices: np.ndarray = np.unique(corners[keep], axis=0)
        vis = geo.visible(self.vertices[:, None], self.vertices[None, :], self.rects)
        length = np.linalg.norm(self.vertices[:, None] - self.vertices[None, :], axis=-1)
        # All-pairs distances between vertices; csgraph treats zeros as "no edge", which is
        # fine because vertices are unique.
        self.vertex_dist = (shortest_path(csr_matrix(np.where(vis, length, 0.0)), directed=False)
                            if len(self.vertices) else np.zeros((0, 0)))
        self.blocks = BlockVisibility(self.width, self.height, obstacles, self.radius)
        self._vertex_class = self.blocks.classify(self.vertices)
        self._goal_index: dict[tuple[float, float], int] = {}
        self._goals = np.zeros((0, 2))
        self._goal_dist = np.zeros((0, len(self.vertices)))  # D_g(v), [G, V]
        self._goal_rows: list[tuple[np.ndarray, np.ndarray]] = []
        self._tensors: dict[str, torch.Tensor] = {}

    @classmethod
    def build(
        cls, width: int, height: int, obstacles: np.ndarray, radius: float = 0.3
    ) -> "VisibilityGraph":
        """Build the graph, all-pairs vertex distances and the per-block visibility tables.

        Args:
            width: map width in blocks.
            height: map height in blocks.
            obstacles: rectangles ``(x0, y0, x1, y1)`` with integer values inside the map.
            radius: agent radius ``r`` (0 gives the plain geometric shortest path).

        Returns:
            The graph, with no goals registered yet.

        Shapes:
            obstacles [R, 4]
        """
        obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4)
        if radius < 0 or not np.all(obstacles[:, :2] < obstacles[:, 2:]):
            raise ValueError("need radius >= 0 and x0 < x1, y0 < y1 for every obstacle")
        return cls(width, height, obstacles, radius)

    # ----- general exact queries (numpy) -----

    def is_free(self, points: np.ndarray) -> np.ndarray:
        """Whether points lie in free configuration space. Shapes: [..., 2] -> [...]."""
        return geo.points_free(np.asarray(points, dtype=np.float64), self.rects,
                               self.width, self.height, self.radius)

    def _dist_to_targets(self, points: np.ndarray) -> np.ndarray:
        """Distance from points to each vertex along a visible segment (inf if hidden).

        Shapes: points [N, 2] -> [N, V]
        """
        out = np.empty((len(points), len(self.vertices)))
        step = max(1, _CHUNK // max(1, len(self.vertices) * len(self.rects)))
        for s in range(0, len(points), step):
            p = points[s:s + step, None]
            seen = geo.visible(p, self.vertices[None], self.rects)
            out[s:s + step] = np.where(seen, np.linalg.norm(self.vertices[None] - p, axis=-1), np.inf)
        return out

    def _goal_distances(self, goals: np.ndarray) -> np.ndarray:
        """``D_g(v)`` for every vertex: ``min_w D[v, w] + |w - g|`` over ``w`` seen from ``g``.

        Shapes: goals [G, 2] -> [G, V]
        """
        to_goal = self._dist_to_targets(goals)
        out = np.empty_like(to_goal)
        step = max(1, _CHUNK // max(1, len(self.vertices) ** 2))
        for s in range(0, len(goals), step):
            out[s:s + step] = (self.vertex_dist[None] + to_goal[s:s + step, None]).min(-1, initial=np.inf)
        out[~self.is_free(goals)] = np.inf
        return out

    def distance(self, points: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Exact ``SD`` for arbitrary pairs (dense visibility test; no goal registration).

        Args:
            points: start positions.
            goals: goal positions, one per start.

        Returns:
            Shortest collision-free distances, ``inf`` where not free or unreachable.

        Shapes:
            points [N, 2], goals [N, 2] -> [N]
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        direct = np.where(geo.visible(points, goals, self.rects),
                          np.linalg.norm(goals - points, axis=-1), np.inf)
        # Goals repeat in practice: compute D_g once per distinct goal.
        unique, inverse = np.unique(goals, axis=0, return_inverse=True)
        to_goal = self._goal_distances(unique)
        via = np.empty(len(points))
        step = max(1, _CHUNK // max(1, len(self.vertices)))
        for s in range(0, len(points), step):
            near = self._dist_to_targets(points[s:s + step])
            via[s:s + step] = (near + to_goal[inverse[s:s + step].reshape(-1)]).min(-1, initial=np.inf)
        ok = self.is_free(points) & self.is_free(goals)
        return np.where(ok, np.minimum(direct, via), np.inf)

    # ----- goal registration -----

    def add_goals(self, goals: np.ndarray) -> np.ndarray:
        """Register goals (idempotent per coordinate) and precompute their tables.

        Args:
            goals: goal positions; a goal outside free space gets ``SD = inf`` everywhere.

        Returns:
            Goal ids (int64), usable as ``goal_ids`` in ``sd``/``sp``.

        Shapes:
            goals [G, 2] -> [G]
        """
        goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        keys = [(float(x), float(y)) for x, y in goals]
        new = [k for k in dict.fromkeys(keys) if k not in self._goal_index]
        if new:
            fresh = np.array(new, dtype=np.float64)
            dist = self._goal_distances(fresh)
            goal_class = self.blocks.classify(fresh)
            for k, (key, d) in enumerate(zip(new, dist)):
                self._goal_index[key] = len(self._goal_index)
                self._goal_rows.append(
                    self.blocks.rows(fresh[k], d, self.vertices, goal_class, k, self._vertex_class))
            self._goals = np.concatenate([self._goals, fresh])
            self._goal_dist = np.concatenate([self._goal_dist, dist])
            self._tensors = self.blocks.pack(self._goal_rows, self._goals, self._goal_dist, self.vertices)
        return np.array([self._goal_index[k] for k in keys], dtype=np.int64)

    @property
    def goals(self) -> np.ndarray:
        """Registered goal positions, indexed by goal id. Shapes: [G, 2]."""
        return self._goals

    # ----- per-step hot path (torch) -----

    def route(self, points: torch.Tensor, goal_ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``SD`` and the next waypoint for many agents at once.

        Args:
            points: agent positions (float64).
            goal_ids: ids returned by ``add_goals``.

        Returns:
            ``(sd, waypoint)``; the waypoint is the goal when it is visible, else the
            argmin vertex; it is the point itself where ``sd`` is 0 or inf.

        Shapes:
            points [..., 2], goal_ids [...] -> [...], [..., 2]
        """
        if points.shape[-1:] != (2,) or points.shape[:-1] != goal_ids.shape:
            raise ValueError(f"points {tuple(points.shape)} and goal_ids {tuple(goal_ids.shape)} disagree")
        if not self._tensors:
            raise ValueError("no goals registered: call add_goals first")
        x = points.reshape(-1, 2).to(torch.float64)
        gid = goal_ids.reshape(-1).to(torch.int64)
        if len(gid) and (int(gid.min()) < 0 or int(gid.max()) >= len(self._goals)):
            raise ValueError("goal id out of range")
        sd, wp = self.blocks.query(self._tensors, x, gid)
        slow = torch.nonzero(torch.isnan(sd)).reshape(-1)
        if len(slow):
            sd[slow], wp[slow] = self._dense_route(x[slow], gid[slow])
        return sd.reshape(goal_ids.shape), wp.reshape(points.shape)

    def _dense_route(self, x: torch.Tensor, gid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Exact route for points outside free blocks: every target against every rectangle.

        Shapes: x [n, 2], gid [n] -> [n], [n, 2]
        """
        t = self._tensors
        targets = torch.cat([t["goals"][gid][:, None], t["vertices"][None].expand(len(x), -1, -1)], 1)
        base = torch.cat([torch.zeros(len(x), 1, dtype=x.dtype), t["goal_dist"][gid]], 1)
        seen = geo.visible(x[:, None], targets, t["rects"])
        free = geo.points_free(x, t["rects"], self.width, self.height, self.radius)
        return geo_pick(x, targets, base, ~seen, free)

    def sd(self, points: torch.Tensor, goal_ids: torch.Tensor) -> torch.Tensor:
        """Shortest collision-free distance to each agent's goal.

        Shapes: points [..., 2], goal_ids [...] -> [...]
        """
        return self.route(points, goal_ids)[0]

    def sp(self, points: torch.Tensor, goal_ids: torch.Tensor, v_max: float) -> torch.Tensor:
        """Tentative velocity: toward the next waypoint, speed ``min(v_max, SD)``.

        Shapes: points [..., 2], goal_ids [...] -> [..., 2]
        """
        sd, wp = self.route(points, goal_ids)
        d = wp - points.to(torch.float64)
        norm = torch.linalg.vector_norm(d, dim=-1, keepdim=True)
        speed = torch.where(torch.isfinite(sd), sd.clamp(max=v_max), 0.0)[..., None]
        return torch.where(norm > 0, d / norm.clamp(min=1e-300) * speed, 0.0)


def geo_pick(x: torch.Tensor, targets: torch.Tensor, base: torch.Tensor,
             blocked: torch.Tensor, free: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Pick the best visible target: ``SD = min |x - t| + base(t)`` and its argmin.

    Targets at the query point itself are skipped for the waypoint (an agent standing on a
    vertex must head for the next one), never for ``SD``. Ties go to the first target, so
    list the goal first.

    Args:
        x: query points.
        targets: candidate targets per point.
        base: distance from each target to the goal (inf for padding).
        blocked: True where the segment to the target is not clear.
        free: whether each query point is free.

    Returns:
        ``(sd, waypoint)``; ``sd`` is inf where not free or nothing is reachable.

    Shapes:
        x [n, 2], targets [n, K, 2], base [n, K], blocked [n, K], free [n] -> [n], [n, 2]
    """
    dist = torch.linalg.vector_norm(targets - x[:, None], dim=-1)
    cost = torch.where(blocked, torch.inf, dist + base)
    sd = cost.amin(-1)
    best = torch.where(dist > 0, cost, torch.inf).argmin(-1)
    wp = targets.gather(1, best[:, None, None].expand(-1, 1, 2))[:, 0]
    ok = free & torch.isfinite(sd) & (sd > 0)
    return torch.where(free, sd, torch.inf), torch.where(ok[:, None], wp, x)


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
        found = []
        step = max(1, (1 << 22) // max(1, len(self.cells) * n_r))
        for s in range(0, n_t, step):
            tg = targets[s:s + step]
            lo = np.minimum(self.cells[:, None, :2], tg[None])[:, :, None]
            hi = np.maximum(self.cells[:, None, 2:], tg[None])[:, :, None]
            # Bounding boxes first; the exact hull test runs only on the survivors.
            c, t, r = np.nonzero((lo[..., 0] <= shrunk[:, 2]) & (shrunk[:, 0] <= hi[..., 0])
                                 & (lo[..., 1] <= shrunk[:, 3]) & (shrunk[:, 1] <= hi[..., 1]))
            hit = geo.cone_hits_rect(self.cells[c], tg[t], shrunk[r])
            found.append(np.unique((self.cell_block[c[hit]] * n_t + s + t[hit]) * n_r + r[hit]))
        key = np.unique(np.concatenate(found)) if found else np.zeros(0, np.int64)
        pair, rect = key // max(1, n_r), key % max(1, n_r)
        status = np.full(n_b * n_t, ALWAYS, dtype=np.int8)
        status[pair] = MAYBE
        status = status.reshape(n_b, n_t)
        corners = geo.inflate(self.rects, -_SHADOW_EPS)[:, [0, 1, 0, 3, 2, 1, 2, 3]].reshape(-1, 4, 2)
        reach = 2.0 * (self.width + self.height)
        for t in np.flatnonzero((status == MAYBE).any(0)):
            away = corners - targets[t]
            far = corners + away / np.linalg.norm(away, axis=-1, keepdims=True) * reach
            shadow = shapely.union_all(shapely.convex_hull(
                shapely.linestrings(np.concatenate([corners, far], axis=1))))
            shapely.prepare(shadow)
            blocks = np.flatnonzero(status[:, t] == MAYBE)
            status[blocks[shapely.covers(shadow, self.free[blocks])], t] = NEVER
        status[shapely.is_empty(self.free)] = NEVER
        status[:, ~geo.points_free(targets, self.rects, self.width, self.height, self.radius)] = NEVER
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
        n_b, n_v = len(self.ij), len(vertices)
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
