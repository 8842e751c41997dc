"""Block network: free blocks, neighbour index, I(x), width check, road cells."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from sim.blocks import DIRECTIONS, BlockGrid, CellType, narrow_blocks, occupancy

# A 6×4 map with one 2×2 building in the middle of the bottom row.
OBSTACLES = np.array([[2, 0, 4, 2]], dtype=np.float64)


def test_free_blocks_and_order():
    grid = BlockGrid.build(6, 4, OBSTACLES)
    assert grid.count == 6 * 4 - 4
    assert not grid.free[2, 0] and not grid.free[3, 1] and grid.free[4, 0]
    # Row-major by j then i.
    keys = grid.coords[:, 1] * 6 + grid.coords[:, 0]
    assert np.all(np.diff(keys) > 0)
    assert np.allclose(grid.centres, grid.coords + 0.5)


def test_neighbour_index_matches_a_plain_loop():
    grid = BlockGrid.build(6, 4, OBSTACLES)
    lookup = {tuple(c): b for b, c in enumerate(grid.coords.tolist())}
    for b, (i, j) in enumerate(grid.coords.tolist()):
        for slot, (di, dj) in enumerate(DIRECTIONS.tolist()):
            assert grid.neighbours[b, slot] == lookup.get((i + di, j + dj), -1)


def test_neighbours_are_symmetric():
    grid = BlockGrid.build(6, 4, OBSTACLES)
    opposite = [2, 3, 0, 1]
    for b in range(grid.count):
        for slot in range(4):
            n = grid.neighbours[b, slot]
            if n >= 0:
                assert grid.neighbours[n, opposite[slot]] == b


@given(st.floats(0, 6, exclude_max=True), st.floats(0, 4, exclude_max=True))
def test_locate_round_trips(x, y):
    grid = BlockGrid.build(6, 4, OBSTACLES)
    b, offset = grid.locate(np.array([x, y]))
    free = grid.free[int(np.floor(x)), int(np.floor(y))]
    if not free:
        assert b == -1
        return
    centre = grid.centres[b]
    assert np.allclose(centre, np.floor([x, y]) + 0.5)  # I(x) = floor(x) + 0.5
    assert np.array_equal(offset, np.array([x, y]) - centre)  # x − I(x)
    assert grid.locate(centre)[0] == b  # I(I(x)) = I(x)


def test_locate_outside_is_minus_one():
    grid = BlockGrid.build(6, 4, OBSTACLES)
    assert grid.locate(np.array([[-0.1, 1], [6, 1], [1, 4.2], [2.5, 0.5]]))[0].tolist() == [-1, -1, -1, -1]


def test_narrow_blocks():
    assert len(narrow_blocks(~occupancy(6, 4, OBSTACLES))) == 0
    # A 1-wide column of free blocks at x=0 next to a wall at x=1.
    free = ~occupancy(6, 4, np.array([[1, 0, 2, 4]]))
    assert {tuple(b) for b in narrow_blocks(free).tolist()} == {(0, 0), (0, 1), (0, 2), (0, 3)}


def test_cell_types_on_a_cross():
    # 6×6 with buildings in the four corners: a plus-shaped road, centre cell is a crossing.
    obstacles = np.array([[0, 0, 2, 2], [4, 0, 6, 2], [0, 4, 2, 6], [4, 4, 6, 6]], dtype=np.float64)
    types = BlockGrid.build(6, 6, obstacles).cell_types()
    assert types[1, 1] == CellType.JUNCTION
    assert types[0, 1] == CellType.JUNCTION  # dead end at the west border (only E neighbour)
    assert types[0, 0] == CellType.OBSTACLE
    # A longer horizontal road.
    obstacles = np.array([[0, 0, 8, 2], [0, 4, 8, 6]], dtype=np.float64)
    types = BlockGrid.build(8, 6, obstacles).cell_types()
    assert types[1, 1] == CellType.HORIZONTAL and types[2, 1] == CellType.HORIZONTAL
    assert types[0, 1] == CellType.JUNCTION  # ends of the road are dead ends
    obstacles = np.array([[0, 0, 2, 8], [4, 0, 6, 8]], dtype=np.float64)
    assert BlockGrid.build(6, 8, obstacles).cell_types()[1, 1] == CellType.VERTICAL


def test_not_a_road_map():
    assert BlockGrid.build(7, 6, np.zeros((0, 4))).cell_types() is None  # odd width
    assert BlockGrid.build(6, 6, np.array([[1, 0, 3, 2]])).cell_types() is None  # not even-aligned
