"""Seeded generator of road-map scenarios (DESIGN §3, §5, §9).

A road map is cut into 2×2-block *cells* aligned to even coordinates; a cell is free or
filled. The generator lays out a Manhattan grid of one-cell roads between rectangular
buildings, then adds variety: a bottleneck (one road, or one long corridor, between two
districts), rarely a small plaza, removed road segments (merged buildings, T-junctions,
corners) and cut segments (dead ends). Every edit keeps the free cells one 4-connected
component. Groups are then placed at block centres at the periphery or at dead ends so that
their routes oppose, cross, or squeeze through the bottleneck.

Everything random comes from the ``numpy.random.Generator`` handed in, so a scenario is a
pure function of its seed; ``generate_set`` derives one child seed per index.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

# Neighbour order E, N, W, S as (dx, dy); fixed so that routes are reproducible.
_STEPS = ((1, 0), (0, 1), (-1, 0), (0, -1))


@dataclass(frozen=True, kw_only=True)
class GeneratorConfig:
    """Knobs of the scenario generator. Sizes are in blocks and must be even.

    Args:
        min_size, max_size: range of map width and height (each drawn independently).
        min_building, max_building: range of a building's side between two roads.
        edge_road_prob: chance that a map edge starts with a road along the wall.
        road_removal_prob: chance per road segment to be filled (merges two buildings).
        dead_end_prob: chance per road segment to be cut, leaving a dead-end stub.
        bottleneck_prob: chance of splitting the map into two districts joined by one road.
        plaza_prob: chance of clearing one small building into a plaza.
        plaza_max_cells: largest building (in cells) that may become a plaza.
        min_groups, max_groups: range of the number of groups.
        min_route: least route length (blocks, 4-connected BFS) from a start to its goal.
        pair_prob: chance that a crossing flow comes as an opposing pair of groups.
        min_loops: least number of independent cycles in the road graph.
        max_agents, horizon, radius, v_max: copied into every scenario (DESIGN §2).
        max_attempts: redraws of a layout (at the drawn size) before giving up.
    """

    min_size: int = 12
    max_size: int = 32
    min_building: int = 2
    max_building: int = 8
    edge_road_prob: float = 0.4
    road_removal_prob: float = 0.2
    dead_end_prob: float = 0.1
    bottleneck_prob: float = 0.35
    plaza_prob: float = 0.08
    plaza_max_cells: int = 4
    min_groups: int = 2
    max_groups: int = 8
    min_route: int = 10
    pair_prob: float = 0.6
    min_loops: int = 1
    max_agents: int = 40
    horizon: int = 500
    radius: float = 0.3
    v_max: float = 0.2
    max_attempts: int = 200

    def __post_init__(self) -> None:
        sizes = (self.min_size, self.max_size, self.min_building, self.max_building)
        if any(v < 2 or v % 2 for v in sizes) or sizes[0] > sizes[1] or sizes[2] > sizes[3]:
            raise ValueError(f"GeneratorConfig: sizes must be even, >= 2, min <= max: {sizes}")
        if not 1 <= self.min_groups <= self.max_groups:
            raise ValueError("GeneratorConfig: need 1 <= min_groups <= max_groups")
        probs = (self.edge_road_prob, self.road_removal_prob, self.dead_end_prob,
                 self.bottleneck_prob, self.plaza_prob, self.pair_prob)
        if not all(0.0 <= v <= 1.0 for v in probs):
            raise ValueError(f"GeneratorConfig: probabilities must lie in [0, 1]: {probs}")


def generate_set(seed: int, count: int, prefix: str,
                 config: GeneratorConfig = GeneratorConfig()) -> list[dict]:
    """Generate ``count`` scenarios named ``f"{prefix}-{i:03d}"``.

    Scenario i is seeded by ``SeedSequence([seed, i])``, so it is the same whatever
    ``count`` is and in every process.

    Args:
        seed: non-negative integer seed of the set.
        count: number of scenarios.
        prefix: name prefix.
        config: generator settings.
    Returns:
        list of scenario dicts (DESIGN §3), ready for ``json.dumps``.
    """
    if seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    return [generate_scenario(np.random.default_rng(np.random.SeedSequence([seed, i])),
                              f"{prefix}-{i:03d}", config) for i in range(count)]


def generate_scenario(rng: np.random.Generator, name: str,
                      config: GeneratorConfig = GeneratorConfig()) -> dict:
    """Generate one road-map scenario.

    Args:
        rng: the only source of randomness.
        name: scenario name.
        config: generator settings.
    Returns:
        scenario dict: version, name, width, height, obstacles (even int corners), groups
        (start/goal at block centres, no count), max_agents, horizon, agent.
    """
    # The size is drawn once, so that sizes whose layouts fail more often stay as likely.
    cw = int(rng.integers(config.min_size // 2, config.max_size // 2 + 1))
    ch = int(rng.integers(config.min_size // 2, config.max_size // 2 + 1))
    for _ in range(config.max_attempts):
        layout = _road_map(rng, cw, ch, config)
        if layout is None:
            continue
        free, corridor = layout
        groups = _place_groups(rng, free, corridor, config)
        if groups is not None:
            return {
                "version": 1, "name": name, "width": 2 * cw, "height": 2 * ch,
                "obstacles": _merge_rectangles(~free), "groups": groups,
                "max_agents": config.max_agents, "horizon": config.horizon,
                "agent": {"radius": float(config.radius), "v_max": float(config.v_max)},
            }
    raise RuntimeError(f"no valid {2 * cw}x{2 * ch} scenario in {config.max_attempts} attempts;"
                       " widen the size range or lower min_route / max_groups")


def cell_grid(scenario: dict) -> np.ndarray:
    """Free cells of a scenario's map: a cell is free when no obstacle meets its interior.

    Args:
        scenario: scenario (or map) dict with even width/height.
    Returns:
        bool array [H/2, W/2], index [cy, cx] with cy = 0 at the bottom; True = free.
    """
    free = np.ones((scenario["height"] // 2, scenario["width"] // 2), dtype=bool)
    for x0, y0, x1, y1 in scenario["obstacles"]:
        # floor/ceil so that an odd corner still fills every cell it touches.
        free[int(y0) // 2:-(-int(y1) // 2), int(x0) // 2:-(-int(x1) // 2)] = False
    return free


def check_scenario(scenario: dict, config: GeneratorConfig = GeneratorConfig()) -> None:
    """Check that a scenario is a road map the generator could have produced.

    Args:
        scenario: scenario dict.
        config: the ranges to check against.
    Raises:
        ValueError: naming the first violated rule and where it is.
    """
    w, h = scenario["width"], scenario["height"]
    if w % 2 or h % 2 or not all(config.min_size <= s <= config.max_size for s in (w, h)):
        raise ValueError(f"size {w}x{h}: must be even, in [{config.min_size}, {config.max_size}]")
    for k, rect in enumerate(scenario["obstacles"]):
        if len(rect) != 4 or not all(type(v) is int and v % 2 == 0 for v in rect):
            raise ValueError(f"obstacles[{k}] = {rect}: corners must be even ints")
        x0, y0, x1, y1 = rect
        if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
            raise ValueError(f"obstacles[{k}] = {rect}: empty or outside the {w}x{h} map")
    free = cell_grid(scenario)
    if not _connected(free):
        raise ValueError("free cells are not one 4-connected component")
    groups, lo, hi = scenario["groups"], config.min_groups, config.max_groups
    if not lo <= len(groups) <= hi:
        raise ValueError(f"{len(groups)} groups, outside [{lo}, {hi}]")
    blocks = np.kron(free, np.ones((2, 2), dtype=bool))
    starts = [_block_of(g["start"], f"groups[{k}].start", blocks) for k, g in enumerate(groups)]
    goals = [_block_of(g["goal"], f"groups[{k}].goal", blocks) for k, g in enumerate(groups)]
    if len(set(starts)) != len(starts):
        raise ValueError("two groups start in the same block")
    for k, (s, g) in enumerate(zip(starts, goals)):
        if s in goals:
            raise ValueError(f"groups[{k}].start shares block {s} with a goal")
        route = _bfs(blocks, s)[g[1], g[0]]
        if route < config.min_route:
            raise ValueError(f"groups[{k}]: route of {route} blocks < {config.min_route}")


def _block_of(point: list, where: str, blocks: np.ndarray) -> tuple[int, int]:
    """Block (bx, by) of a point that must be a free block's centre."""
    x, y = point
    bx, by = int(np.floor(x)), int(np.floor(y))
    if type(x) is not float or type(y) is not float or x - bx != 0.5 or y - by != 0.5:
        raise ValueError(f"{where} = {point}: not a block centre given as floats")
    if not (0 <= bx < blocks.shape[1] and 0 <= by < blocks.shape[0] and blocks[by, bx]):
        raise ValueError(f"{where} = {point}: not in a free block")
    return bx, by


def _bfs(free: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """Hop distances on a bool grid from ``source`` = (x, y); -1 where unreachable."""
    h, w = free.shape
    dist = np.full((h, w), -1, dtype=np.int64)
    dist[source[1], source[0]] = 0
    queue = deque([source])
    while queue:
        x, y = queue.popleft()
        for dx, dy in _STEPS:
            nx, ny = x + dx, y + dy
            if 0 <= nx < w and 0 <= ny < h and free[ny, nx] and dist[ny, nx] < 0:
                dist[ny, nx] = dist[y, x] + 1
                queue.append((nx, ny))
    return dist


def _connected(free: np.ndarray) -> bool:
    """True when the free cells are non-empty and one 4-connected component."""
    ys, xs = np.nonzero(free)
    return len(xs) > 0 and int((_bfs(free, (int(xs[0]), int(ys[0]))) >= 0).sum()) == len(xs)


def _road_lines(rng: np.random.Generator, n: int, config: GeneratorConfig) -> list[int] | None:
    """Cell indices of one-cell roads along an axis of n cells, buildings in between."""
    lo, hi = config.min_building // 2, config.max_building // 2
    roads = [0] if rng.random() < config.edge_road_prob else []
    pos = len(roads)
    while pos < n:
        start, pos = pos, pos + int(rng.integers(lo, hi + 1))
        if pos >= n:
            # The last building runs into the wall; it must still be a legal size.
            return roads if n - start >= lo and len(roads) >= 2 else None
        roads.append(pos)
        pos += 1
    return roads if len(roads) >= 2 else None


def _road_map(rng: np.random.Generator, cw: int, ch: int,
              config: GeneratorConfig) -> tuple[np.ndarray, set] | None:
    """Free cells [ch, cw] of a varied Manhattan grid, and the bottleneck corridor cells."""
    xroads, yroads = _road_lines(rng, cw, config), _road_lines(rng, ch, config)
    if xroads is None or yroads is None:
        return None
    free = np.zeros((ch, cw), dtype=bool)
    free[:, xroads] = True
    free[yroads, :] = True
    locked = np.zeros_like(free)
    if rng.random() < config.bottleneck_prob:
        # Work on transposed views for a vertical corridor; writes go through to free.
        along_x = rng.random() < 0.5
        view, lock = (free, locked) if along_x else (free.T, locked.T)
        lines, cross = (xroads, yroads) if along_x else (yroads, xroads)
        span = int(rng.integers(1, min(3, len(lines) - 1) + 1))
        i = int(rng.integers(0, len(lines) - span))
        band = slice(lines[i] + 1, lines[i + span])
        row = int(rng.choice(cross))
        view[:, band] = False
        view[row, band] = True
        lock[:, band] = True
    if rng.random() < config.plaza_prob:
        _open_plaza(rng, free, locked, xroads, yroads, config)
    corridor = {(int(x), int(y)) for y, x in zip(*np.nonzero(free & locked))}
    segments = _segments(free)
    for k in rng.permutation(len(segments)):
        seg = segments[k]
        if any(locked[y, x] for x, y in seg):
            continue
        u = rng.random()
        if u < config.road_removal_prob:
            cut = seg
        elif u < config.road_removal_prob + config.dead_end_prob and len(seg) >= 2:
            keep = int(rng.integers(1, len(seg)))
            cut = seg[keep:] if rng.random() < 0.5 else seg[:-keep]
        else:
            continue
        trial = free.copy()
        for x, y in cut:
            trial[y, x] = False
        # Only edits that keep one connected component are taken (no unreachable pockets),
        # and enough loops: a tree of roads is one corridor in disguise, with no route choice.
        if _connected(trial) and _loops(trial) >= config.min_loops:
            free = trial
    return (free, corridor) if _connected(free) and _loops(free) >= config.min_loops else None


def _loops(free: np.ndarray) -> int:
    """Independent cycles of the cell graph (edges - nodes + 1, for a connected one)."""
    edges = (free[:, 1:] & free[:, :-1]).sum() + (free[1:, :] & free[:-1, :]).sum()
    return int(edges) - int(free.sum()) + 1


def _open_plaza(rng: np.random.Generator, free: np.ndarray, locked: np.ndarray,
                xroads: list[int], yroads: list[int], config: GeneratorConfig) -> None:
    """Clear one small building (outside the bottleneck band) into a plaza, in place."""
    ch, cw = free.shape
    xs, ys = [-1, *xroads, cw], [-1, *yroads, ch]
    rects = [(a + 1, b, c + 1, d) for a, b in zip(xs, xs[1:]) for c, d in zip(ys, ys[1:])
             if b - a > 1 and d - c > 1 and (b - a - 1) * (d - c - 1) <= config.plaza_max_cells
             and not locked[c + 1:d, a + 1:b].any()]
    if rects:
        x0, x1, y0, y1 = rects[int(rng.integers(len(rects)))]
        free[y0:y1, x0:x1] = True


def _segments(free: np.ndarray) -> list[list[tuple[int, int]]]:
    """Maximal straight runs of road cells with no side branch.

    A run along a row holds free cells whose N and S neighbours are filled (so it ends at
    junctions, walls or dead ends); columns likewise. Returns lists of (x, y) cells.
    """
    runs = []
    for grid, swap in ((free, False), (free.T, True)):
        pad = np.pad(grid, 1)
        plain = np.pad(grid & ~pad[2:, 1:-1] & ~pad[:-2, 1:-1], ((0, 0), (1, 1)))
        for r, row in enumerate(plain.astype(np.int8)):
            edges = np.flatnonzero(np.diff(row))
            for c0, c1 in zip(edges[::2], edges[1::2]):
                runs.append([(r, c) if swap else (c, r) for c in range(int(c0), int(c1))])
    return runs


def _place_groups(rng: np.random.Generator, free: np.ndarray, corridor: set,
                  config: GeneratorConfig) -> list[dict] | None:
    """Pick group starts and goals that force opposing, crossing and bottleneck flows.

    The first flow is an opposing pair (A->B, B->A), through the bottleneck when the map has
    one; later flows cross existing routes at a junction, some again as opposing pairs.
    Returns None when the map cannot hold the drawn number of groups.
    """
    ch, cw = free.shape
    pad = np.pad(free, 1).astype(np.int64)
    deg = pad[1:-1, 2:] + pad[1:-1, :-2] + pad[2:, 1:-1] + pad[:-2, 1:-1]
    cells = [(int(x), int(y)) for y, x in zip(*np.nonzero(free))]
    ends = [(x, y) for x, y in cells
            if deg[y, x] == 1 or x in (0, cw - 1) or y in (0, ch - 1)]
    if len(ends) < 4:
        ends = cells
    dist = {c: _bfs(free, c) for c in ends}
    # Cells k apart hold blocks up to 2k + 1 apart; the block check below is exact.
    pairs = [(p, q) for p in ends for q in ends if dist[q][p[1], p[0]] >= config.min_route // 2]
    if not pairs:
        return None
    weight = np.array([float(dist[q][p[1], p[0]]) ** 2 for p, q in pairs])
    weight /= weight.sum()
    blocks = np.kron(free, np.ones((2, 2), dtype=bool))
    block_dist: dict = {}
    n = int(rng.integers(config.min_groups, config.max_groups + 1))
    groups: list[dict] = []
    used: set = set()
    axes: dict = {}
    while len(groups) < n:
        two = n - len(groups) >= 2 and (not groups or rng.random() < config.pair_prob)
        wanted = ["corridor"] if corridor and (not groups or rng.random() < 0.3) else []
        wanted += ["cross", "touch", "any"] if groups else ["any"]
        placed = None
        for kind in wanted:
            for k in rng.choice(len(pairs), size=min(len(pairs), 200), p=weight):
                p, q = pairs[k]
                route = _route(dist[q], p)
                if _flow_kind_ok(kind, route, corridor, axes):
                    placed = _assign_blocks(rng, p, q, two, used, blocks, block_dist, config)
                    if placed is not None:
                        break
            if placed is not None:
                break
        if placed is None:
            return None
        for cell, cell_axes in route.items():
            axes.setdefault(cell, set()).update(cell_axes)
        for s, g in placed:
            used.update((s, g))
            groups.append({"start": [s[0] + 0.5, s[1] + 0.5], "goal": [g[0] + 0.5, g[1] + 0.5]})
    return groups


def _route(dist_to_goal: np.ndarray, start: tuple[int, int]) -> dict:
    """Shortest cell route from start down the goal's BFS field, ties broken E, N, W, S.

    Returns:
        dict from each cell (x, y) of the route, in order, to the axes ('x', 'y') of the
        moves into and out of it.
    """
    h, w = dist_to_goal.shape
    x, y = start
    route: dict = {start: set()}
    while dist_to_goal[y, x] > 0:
        for dx, dy in _STEPS:
            nx, ny = x + dx, y + dy
            if 0 <= nx < w and 0 <= ny < h and dist_to_goal[ny, nx] == dist_to_goal[y, x] - 1:
                route[(x, y)].add("x" if dy == 0 else "y")
                x, y = nx, ny
                route[(x, y)] = {"x" if dy == 0 else "y"}
                break
    return route


def _flow_kind_ok(kind: str, route: dict, corridor: set, axes: dict) -> bool:
    """Whether a route makes the wanted kind of flow against the routes placed so far."""
    if kind == "corridor":
        return any(c in corridor for c in route)
    if kind == "cross":
        # Straight through a cell that an earlier route passes along the other axis.
        return any(c in axes and a and not (a & axes[c]) for c, a in route.items())
    if kind == "touch":
        return any(c in axes for c in route)
    return True


def _assign_blocks(rng: np.random.Generator, p: tuple, q: tuple, two: bool, used: set,
                   blocks: np.ndarray, block_dist: dict,
                   config: GeneratorConfig) -> list[tuple] | None:
    """Blocks for p->q (and q->p when ``two``): unused, and at least min_route apart."""
    def cell_blocks(cell: tuple, taken: set) -> list[tuple[int, int]]:
        options = [(2 * cell[0] + dx, 2 * cell[1] + dy) for dy in (0, 1) for dx in (0, 1)]
        return [options[i] for i in rng.permutation(4) if options[i] not in taken]

    def far(s: tuple, g: tuple) -> bool:
        if s not in block_dist:
            block_dist[s] = _bfs(blocks, s)
        return block_dist[s][g[1], g[0]] >= config.min_route

    chosen: list[tuple] = []
    taken = set(used)
    for a, b in ((p, q), (q, p))[: 2 if two else 1]:
        pick = next(((s, g) for s in cell_blocks(a, taken) for g in cell_blocks(b, taken)
                     if s != g and far(s, g)), None)
        if pick is None:
            return None
        chosen.append(pick)
        taken.update(pick)
    return chosen


def _merge_rectangles(filled: np.ndarray) -> list[list[int]]:
    """Cover filled cells by few disjoint rectangles: greedy row runs grown upwards.

    Args:
        filled: bool [ch, cw], True = obstacle cell.
    Returns:
        list of [x0, y0, x1, y1] in blocks (plain ints, even), disjoint, covering filled.
    """
    ch, cw = filled.shape
    done = np.zeros_like(filled)
    rects = []
    for y in range(ch):
        x = 0
        while x < cw:
            if not filled[y, x] or done[y, x]:
                x += 1
                continue
            open_run = filled[y, x:] & ~done[y, x:]
            x1 = x + (int(np.argmin(open_run)) if not open_run.all() else len(open_run))
            y1 = y + 1
            while y1 < ch and filled[y1, x:x1].all() and not done[y1, x:x1].any():
                y1 += 1
            done[y:y1, x:x1] = True
            rects.append([2 * x, 2 * y, 2 * x1, 2 * y1])
            x = x1
    return rects
