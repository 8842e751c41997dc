"""Every registered family draws what the Layout contract promises (sim/generator/layout.py)."""

import numpy as np
import pytest

from sim.blocks import BlockGrid
from sim.generator import FAMILIES, Layout
from sim.generator.grid import connected, degree, merge_rectangles
from sim.rules import allowed_moves, rule_graph
from scipy.sparse.csgraph import connected_components

SIZES = [(12, 12), (12, 22), (20, 16), (32, 32), (40, 26), (64, 64), (48, 60)]


def _layouts(family: str, seeds=range(6)) -> list[tuple[int, int, Layout]]:
    out = []
    for width, height in SIZES:
        for seed in seeds:
            rng = np.random.default_rng([seed, width, height])
            drawn = next((lay for lay in (FAMILIES[family](rng, width, height) for _ in range(50)) if lay), None)
            assert drawn is not None, (family, width, height, seed)
            out.append((width, height, drawn))
    return out


@pytest.fixture(scope="module", params=sorted(FAMILIES))
def drawn(request):
    return request.param, _layouts(request.param)


def test_registry_names_modules_with_a_layout():
    assert {"roads", "rings", "corridors"} <= set(FAMILIES)
    assert "roads_v1" not in FAMILIES  # v1 keeps its own generator
    assert all(callable(f) for f in FAMILIES.values())


def test_layouts_are_cells_of_the_map_and_connected(drawn):
    family, layouts = drawn
    for width, height, lay in layouts:
        assert lay.cells.shape == (width // 2, height // 2), family
        assert lay.cells.dtype == bool and connected(lay.cells), (family, width, height)


def test_sites_are_free_distinct_cells_with_kinds(drawn):
    family, layouts = drawn
    for _, _, lay in layouts:
        assert len(lay.sites) >= 4 and len(lay.kinds) == len(lay.sites)
        assert len({tuple(s) for s in lay.sites.tolist()}) == len(lay.sites)
        assert lay.cells[lay.sites[:, 0], lay.sites[:, 1]].all()
        assert all(k and k.isidentifier() for k in lay.kinds)


def test_maps_are_road_maps_the_expert_drives(drawn):
    # Cells of 2×2 blocks at even coordinates: the expert's block graph exists and is strongly connected.
    family, layouts = drawn
    for width, height, lay in layouts[::3]:
        obstacles = np.asarray(merge_rectangles(~lay.cells.T), dtype=np.float64).reshape(-1, 4)
        assert (obstacles % 2 == 0).all()
        grid = BlockGrid.build(width, height, obstacles)
        assert grid.cell_types() is not None
        n, _ = connected_components(rule_graph(grid, allowed_moves(grid)), directed=True, connection="strong")
        assert n == 1, (family, width, height)


def test_same_rng_state_same_layout(drawn):
    family, _ = drawn
    a = FAMILIES[family](np.random.default_rng(7), 32, 24)
    b = FAMILIES[family](np.random.default_rng(7), 32, 24)
    assert (a is None and b is None) or (np.array_equal(a.cells, b.cells) and np.array_equal(a.sites, b.sites)
                                         and a.kinds == b.kinds)


def test_families_have_their_features():
    def cells(family):
        return [lay.cells.T for _, _, lay in _layouts(family, range(3))]

    roads = cells("roads")
    # Avenues: a 2×2 square of free cells somewhere (two-cell-wide roads crossing).
    assert any((f[1:, 1:] & f[:-1, 1:] & f[1:, :-1] & f[:-1, :-1]).any() for f in roads)
    corridors = cells("corridors")
    assert all((degree(f)[f] == 1).any() for f in corridors)  # dead ends everywhere
    assert any((degree(f)[f] == 3).any() for f in corridors) and any((degree(f)[f] == 4).any() for f in corridors)
    # Rings: every map has a loop, and most hubs sit on a cycle.
    for f in cells("rings"):
        edges = (f[:, 1:] & f[:, :-1]).sum() + (f[1:, :] & f[:-1, :]).sum()
        assert edges - f.sum() + 1 >= 1
    kinds = {name: {k for _, _, lay in _layouts(name, range(3)) for k in lay.kinds} for name in ("roads", "rings", "corridors")}
    assert kinds["roads"] >= {"gate", "dead_end", "kerb"}
    assert kinds["rings"] == {"gate", "hub"}
    assert kinds["corridors"] >= {"dead_end", "room", "exit"}


def test_layout_contract_refuses_bad_drawings():
    cells = np.zeros((3, 3), dtype=bool)
    cells[1, :] = True
    with pytest.raises(ValueError, match="free cells"):
        Layout(cells=cells, sites=np.array([[0, 0]]), kinds=("wall",))
    with pytest.raises(ValueError, match="one kind each"):
        Layout(cells=cells, sites=np.array([[1, 0]]), kinds=())
