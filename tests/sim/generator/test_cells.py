"""The cell-grid helpers the rooms, aisles, halls and mixed families share (sim.generator._cells)."""

import numpy as np
import pytest

from sim.generator._cells import (assemble, beside_walls, cell_size, doorways, fitted, join, oriented,
                                  spaced)
from sim.generator.layout import Layout


def test_cell_size_halves_even_sides_and_refuses_odd_ones():
    assert cell_size(12, 64) == (6, 32)
    for bad in ((13, 12), (12, 2)):
        with pytest.raises(ValueError):
            cell_size(*bad)


def test_spaced_keeps_cells_apart_and_leaves_none_out():
    rng = np.random.default_rng(0)
    candidates = np.argwhere(np.ones((9, 7), dtype=bool))
    for spacing in (1, 2, 3):
        taken = spaced(rng, candidates, spacing)
        gaps = np.abs(taken[:, None] - taken[None]).max(-1) + spacing * np.eye(len(taken), dtype=int)
        assert gaps.min() >= spacing
        # Greedy and maximal: every candidate lies near some taken cell.
        assert (np.abs(candidates[:, None] - taken[None]).max(-1).min(1) < spacing).all()
    assert len(spaced(rng, np.zeros((0, 2), dtype=np.int64), 2)) == 0


def test_beside_walls_finds_the_edge_and_filled_neighbours():
    cells = np.ones((5, 5), dtype=bool)
    cells[2, 2] = False
    found = {tuple(c) for c in beside_walls(cells).tolist()}
    ring = {(a, b) for a in range(5) for b in range(5) if a in (0, 4) or b in (0, 4)}
    assert found == ring | {(1, 2), (3, 2), (2, 1), (2, 3)}


def test_doorways_are_straight_through_one_cell_walls():
    # Rooms 0 (x 0-1), 1 (x 3-4, y 0-1) and 2 (x 3-4, y 3-4); walls at x = 2 and y = 2 for x >= 3.
    labels = np.full((5, 5), -1)
    labels[0:2, :] = 0
    labels[3:5, 0:2] = 1
    labels[3:5, 3:5] = 2
    found = dict(doorways(labels, labels >= 0))
    assert sorted(found) == [(0, 1), (0, 2), (1, 2)]
    assert found[(0, 1)].tolist() == [[2, 0], [2, 1]]
    assert found[(1, 2)].tolist() == [[3, 2], [4, 2]]
    # The T cell (2, 2) joins nothing straight through.
    assert [2, 2] not in np.concatenate(list(found.values())).tolist()


def test_join_is_a_spanning_tree_plus_loops():
    pairs = [(i, j) for i in range(5) for j in range(i + 1, 5)]
    rng = np.random.default_rng(1)
    assert len(join(rng, pairs, 5, loop_prob=0.0)) == 4
    assert join(rng, pairs, 5, loop_prob=1.0) == list(range(len(pairs)))
    # Priority: the pairs ranked first make the tree (here, the star around region 0).
    star = join(rng, pairs, 5, 0.0, priority=[0 if 0 in p else 1 for p in pairs])
    assert [pairs[k] for k in star] == [(0, 1), (0, 2), (0, 3), (0, 4)]


def _corner(rng, cw, ch):
    """An asymmetric drawing: one filled cell at the origin, one site beside it."""
    cells = np.ones((cw, ch), dtype=bool)
    cells[0, 0] = False
    return assemble(cells, [("mark", np.array([[1, 0]]))])


def test_oriented_turns_and_mirrors_the_drawing():
    seen = set()
    for seed in range(40):
        layout = oriented(np.random.default_rng(seed), 6, 4, _corner)
        assert layout.cells.shape == (6, 4) and layout.cells.sum() == 23
        (a, b), = np.argwhere(~layout.cells)
        (sa, sb), = layout.sites
        assert abs(sa - a) + abs(sb - b) == 1  # the site stays beside the filled cell
        seen.add((int(a), int(b), int(sa - a), int(sb - b)))
    assert len(seen) == 8  # four corners, and the site beside each along either side


def test_assemble_keeps_the_first_kind_of_a_cell():
    parts = [("a", np.array([[0, 0], [1, 1]])), ("b", np.array([[1, 1], [2, 2]]))]
    layout = assemble(np.ones((3, 3), dtype=bool), parts)
    assert layout.sites.tolist() == [[0, 0], [1, 1], [2, 2]] and layout.kinds == ("a", "a", "b")


def test_fitted_gives_none_when_nothing_fits():
    assert fitted(np.random.default_rng(0), 6, 6, lambda rng, w, h: None) is None
    few = fitted(np.random.default_rng(0), 6, 6, _corner)
    assert few is None  # one site is too few for the common code
    many = lambda rng, w, h: Layout(np.ones((w, h), dtype=bool), np.argwhere(np.ones((w, h), dtype=bool)),
                                    ("x",) * (w * h))
    assert len(fitted(np.random.default_rng(0), 6, 6, many).sites) == 36
