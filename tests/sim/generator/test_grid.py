"""Grid helpers shared by the families: hop distances, bottlenecks, rectangles (sim/generator/grid.py)."""

from collections import deque

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.generator.grid import Hops, bottlenecks, connected, loops, merge_rectangles

grids = st.integers(0, 2**32 - 1).map(lambda s: np.random.default_rng(s).random((9, 13)) < 0.6)


def _bfs(free, source):
    """The plain queue BFS the compiled one replaces."""
    dist = np.full(free.shape, -1)
    dist[source[1], source[0]] = 0
    queue = deque([source])
    while queue:
        x, y = queue.popleft()
        for dx, dy in ((1, 0), (0, 1), (-1, 0), (0, -1)):
            nx, ny = x + dx, y + dy
            if 0 <= nx < free.shape[1] and 0 <= ny < free.shape[0] and free[ny, nx] and dist[ny, nx] < 0:
                dist[ny, nx] = dist[y, x] + 1
                queue.append((nx, ny))
    return dist


@settings(max_examples=30, deadline=None)
@given(free=grids)
def test_hops_equal_a_plain_bfs(free):
    sources = [(int(x), int(y)) for y, x in np.argwhere(free)[:5]]
    if sources:
        assert all(np.array_equal(f, _bfs(free, s)) for f, s in zip(Hops(free)(sources), sources))


@settings(max_examples=30, deadline=None)
@given(free=grids)
def test_rectangles_cover_exactly_the_filled_cells(free):
    covered = np.zeros(free.shape, dtype=int)
    for x0, y0, x1, y1 in merge_rectangles(~free):
        covered[y0 // 2:y1 // 2, x0 // 2:x1 // 2] += 1
    assert np.array_equal(covered, (~free).astype(int))


def test_bottlenecks_are_the_cut_cells_between_sizeable_parts():
    free = np.zeros((5, 11), dtype=bool)
    free[:, :5] = free[:, 6:] = True  # two 5×5 halls
    free[2, 5] = True  # joined by one door
    assert connected(free)
    # The door and the hall cells on either side of it are cuts; nothing else is.
    assert bottlenecks(free) == {(4, 2), (5, 2), (6, 2)}
    stub = np.zeros((3, 8), dtype=bool)
    stub[:, :6] = True
    stub[1, 6:] = True  # a dead-end stub of two cells: its root cuts it off, but it is small
    assert bottlenecks(stub, min_share=0.2) == set()


def test_loops_count_independent_cycles():
    ring = np.ones((4, 4), dtype=bool)
    ring[1:3, 1:3] = False
    assert loops(ring) == 1
    ring[0, 1] = False
    assert loops(ring) == 0
