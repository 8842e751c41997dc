"""Baseline and expert policies (DESIGN §5)."""

from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.sparse.csgraph import connected_components

from sim.blocks import DIRECTIONS, BlockGrid, CellType
from sim.maps import load, parse_scenario
from sim.rules import BaselinePolicy, ExpertPolicy, NotARoadMapError, allowed_moves, rule_graph, successors
from sim.world import World

ROOT = Path(__file__).resolve().parents[2] / "scenarios"
SHIPPED = sorted(ROOT.glob("*/*.json"))

# 6×6 plus-shaped road: four corner buildings, a crossing in the middle, dead ends at the borders.
CROSS = {
    "version": 1, "name": "cross", "width": 6, "height": 6,
    "obstacles": [[0, 0, 2, 2], [4, 0, 6, 2], [0, 4, 2, 6], [4, 4, 6, 6]],
    "groups": [{"start": [0.5, 2.5], "goal": [5.5, 3.5]}],
}
# 10×6 horizontal street between two long buildings.
STREET = {
    "version": 1, "name": "street", "width": 10, "height": 6,
    "obstacles": [[0, 0, 10, 2], [0, 4, 10, 6]],
    "groups": [{"start": [0.5, 2.5], "goal": [9.5, 3.5]}],
}


def _world(data):
    return World.for_scenario(parse_scenario(data))


def test_directed_block_graph_is_strongly_connected_on_every_generated_map():
    # Every shipped set, v1 and v2, of every family (scenarios/sets.json).
    assert {p.parent.name for p in SHIPPED} >= {"il_train", "rl_train", "validation", "test", "il_train_v1",
                                                 "rl_train_v1", "test_v1"}
    for path in SHIPPED:
        grid = BlockGrid.from_map(load(path))
        graph = rule_graph(grid, allowed_moves(grid))
        n, _ = connected_components(graph, directed=True, connection="strong")
        assert n == 1, path.name


def test_lanes_drive_on_the_right():
    world = _world(STREET)
    moves = allowed_moves(world.grid)
    for b, (i, j) in enumerate(world.grid.coords.tolist()):
        kind = world.grid.cell_types()[i // 2, j // 2]
        if kind == CellType.HORIZONTAL:
            assert moves[b, 0] == (0 if j % 2 == 0 else 2)  # bottom row E, top row W
            assert moves[b, 1] == -1


def test_junction_circulates_counter_clockwise_with_exits():
    world = _world(CROSS)
    moves = allowed_moves(world.grid)
    centre = {(2, 2): (0, 3), (3, 2): (1, 0), (3, 3): (2, 1), (2, 3): (3, 2)}  # BL, BR, TR, TL: (circ, exit)
    for (i, j), expected in centre.items():
        b = world.grid.index[i, j]
        assert tuple(moves[b]) == expected


def test_successors_stay_in_free_space():
    for data in (CROSS, STREET):
        world = _world(data)
        succ = successors(world.grid, allowed_moves(world.grid))
        assert np.all(succ[:, 0] >= 0)


def _expert_moves(world, positions):
    policy = ExpertPolicy(world)
    ids = torch.zeros(len(positions), dtype=torch.long)
    return policy(torch.as_tensor(positions, dtype=torch.float64), ids)


def test_expert_moves_along_an_allowed_direction():
    world = _world(CROSS)
    moves = allowed_moves(world.grid)
    rng = np.random.default_rng(0)
    pts = world.grid.centres[rng.integers(0, world.grid.count, 200)] + rng.uniform(-0.2, 0.2, (200, 2))
    free = world.graph.is_free(pts)
    pts = pts[free]
    v = _expert_moves(world, pts).numpy()
    blocks = world.grid.locate(pts)[0]
    goal_block = world.grid.locate(world.goals[0].numpy())[0]
    for p, vel, b in zip(pts, v, blocks):
        if b == goal_block:
            continue
        allowed = [DIRECTIONS[m] for m in moves[b] if m >= 0]
        # The along-track component is one of the allowed moves (centring only adds a sideways pull).
        assert any(np.dot(vel, d) > 0 and abs(d[0] * vel[1] - d[1] * vel[0]) <= 0.5 * 0.5 + 1e-9 for d in allowed), (p, vel)
        assert np.linalg.norm(vel) <= world.v_max + 1e-9


def test_expert_takes_the_exit_toward_the_goal():
    # On the cross, from the junction's BR block the goal (east dead end, top row) is reached by the E exit.
    world = _world(CROSS)
    v = _expert_moves(world, np.array([[3.5, 2.5]]))[0]
    assert v[0] > 0.1 and abs(v[1]) < 1e-9


def test_expert_refuses_maps_that_are_not_road_maps():
    data = dict(STREET, width=11, obstacles=[[0, 0, 11, 2], [0, 4, 11, 6]], name="odd")
    with pytest.raises(NotARoadMapError, match="not a road map"):
        ExpertPolicy(_world(data))


def test_baseline_is_the_shortest_path_velocity():
    world = _world(STREET)
    x = torch.tensor([[1.0, 2.5], [5.0, 3.2]], dtype=torch.float64)
    ids = torch.zeros(2, dtype=torch.long)
    v = BaselinePolicy(world)(x, ids)
    assert torch.allclose(v, world.graph.sp(x, ids, world.v_max), atol=1e-8)
    assert torch.all(torch.linalg.vector_norm(v, dim=-1) <= world.v_max + 1e-12)
