"""Seeded generator of road-map scenarios (DESIGN §3, §5, §9).

A road map is cut into 2×2-block *cells* aligned to even coordinates; a cell is free or
filled. The generator lays out a Manhattan grid of one-cell roads between rectangular
buildings, then adds variety: a bottleneck (one road, or one long corridor, between two
districts), rarely a small plaza, removed road segments (merged buildings, T-junctions,
corners) and cut segments (dead ends). Every edit keeps the free cells one 4-connected
component. Groups are then placed at block centres at the periphery or at dead ends so that
their routes oppose, cross, or squeeze through the bottleneck (``sim.generator.groups_v1``).
Blocks, their connectivity and neighbours come from ``sim.blocks``.

Everything random comes from the ``numpy.random.Generator`` handed in, so a scenario is a
pure function of its seed; ``generate_set`` derives one child seed per index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.blocks import BlockGrid, occupancy
from sim.generator.grid import connected, edit_runs, hop_distances, loops, merge_rectangles
from sim.generator.groups_v1 import place_groups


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
        groups = place_groups(rng, free, corridor, config)
        if groups is not None:
            return {
                "version": 1, "name": name, "width": 2 * cw, "height": 2 * ch,
                "obstacles": merge_rectangles(~free), "groups": groups,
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
    # Any occupied block fills its cell, so that an odd corner still fills every cell it touches.
    return _cells(~occupancy(scenario["width"], scenario["height"], scenario["obstacles"]))


def _cells(free_blocks: np.ndarray) -> np.ndarray:
    """Free cells from free blocks: a cell is free when its four blocks are. Shapes: [W, H] -> [H/2, W/2]."""
    w, h = free_blocks.shape
    return free_blocks.reshape(w // 2, 2, h // 2, 2).all(axis=(1, 3)).T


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
    grid = BlockGrid.build(w, h, np.asarray(scenario["obstacles"]))
    if not connected(_cells(grid.free)):
        raise ValueError("free cells are not one 4-connected component")
    groups, lo, hi = scenario["groups"], config.min_groups, config.max_groups
    if not lo <= len(groups) <= hi:
        raise ValueError(f"{len(groups)} groups, outside [{lo}, {hi}]")
    starts = [_block_of(g["start"], f"groups[{k}].start", grid) for k, g in enumerate(groups)]
    goals = [_block_of(g["goal"], f"groups[{k}].goal", grid) for k, g in enumerate(groups)]
    if len(set(starts)) != len(starts):
        raise ValueError("two groups start in the same block")
    for k, (s, g) in enumerate(zip(starts, goals)):
        if s in goals:
            raise ValueError(f"groups[{k}].start shares block {s} with a goal")
        route = hop_distances(grid.free.T, s)[g[1], g[0]]
        if route < config.min_route:
            raise ValueError(f"groups[{k}]: route of {route} blocks < {config.min_route}")


def _block_of(point: list, where: str, grid: BlockGrid) -> tuple[int, int]:
    """Block (bx, by) of a point that must be a free block's centre."""
    x, y = point
    block, offset = grid.locate([x, y]) if type(x) is float and type(y) is float else (-1, None)
    if offset is None or offset.any():
        raise ValueError(f"{where} = {point}: not a block centre given as floats")
    if block < 0:
        raise ValueError(f"{where} = {point}: not in a free block")
    bx, by = grid.coords[block]
    return int(bx), int(by)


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
    free = edit_runs(rng, free, locked, config.road_removal_prob, config.dead_end_prob, config.min_loops)
    return (free, corridor) if connected(free) and loops(free) >= config.min_loops else None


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
