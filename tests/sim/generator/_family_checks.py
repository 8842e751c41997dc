"""Checks every map family of v2 must pass, shared by the families' test files.

A family's layout must be usable as drawn: a valid map (DESIGN §3), a road map whose expert's
directed block graph is strongly connected (DESIGN §5), one component, and enough sites spread
over the map for the common code to place groups with long routes.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import connected_components

from sim.blocks import BlockGrid, components
from sim.generator.layout import Layout
from sim.maps import parse
from sim.rules import allowed_moves, rule_graph

# Sides in blocks: the smallest, the largest, and non-square maps of both orientations.
SIZES = [(12, 12), (16, 16), (24, 24), (32, 32), (48, 48), (64, 64), (20, 36), (36, 20), (12, 64), (64, 14)]


def obstacles(layout: Layout) -> list[list[int]]:
    """One rectangle per filled cell, in blocks (the common code merges them; the test need not)."""
    return [[2 * a, 2 * b, 2 * a + 2, 2 * b + 2] for a, b in np.argwhere(~layout.cells).tolist()]


def check_layout(layout: Layout, width: int, height: int) -> None:
    """Assert everything the common code and the expert rely on."""
    cw, ch = width // 2, height // 2
    assert layout.cells.shape == (cw, ch) and layout.cells.dtype == bool
    assert int(components(layout.cells).max()) == 0, "free cells are not one 4-connected component"

    sites = layout.sites
    assert sites.dtype == np.int64 and len(sites) >= 6, f"{len(sites)} sites"
    assert layout.cells[sites[:, 0], sites[:, 1]].all()
    assert len({(a, b) for a, b in sites.tolist()}) == len(sites), "a cell is named twice"
    assert all(isinstance(k, str) and k for k in layout.kinds)
    span = sites.max(axis=0) - sites.min(axis=0)
    assert span[0] >= cw // 2 or span[1] >= ch // 2, f"sites span only {span} cells"

    spec = parse({"version": 1, "name": "family", "width": width, "height": height,
                  "obstacles": obstacles(layout)})
    grid = BlockGrid.from_map(spec)
    assert grid.cell_types() is not None
    count, _ = connected_components(rule_graph(grid, allowed_moves(grid)), directed=True, connection="strong")
    assert count == 1, "the expert's directed block graph is not strongly connected"


def check_deterministic(family, seed: int, width: int, height: int) -> None:
    """The same rng state gives the same layout, byte for byte."""
    first = family(np.random.default_rng(seed), width, height)
    second = family(np.random.default_rng(seed), width, height)
    assert first.cells.tobytes() == second.cells.tobytes()
    assert first.sites.tobytes() == second.sites.tobytes() and first.kinds == second.kinds


def openings(cells: np.ndarray) -> np.ndarray:
    """Free cells that are one-cell openings: filled (or the map's edge) on two opposite sides.

    Shapes:
        cells: [W, H] bool -> [W, H] bool
    """
    pad = np.pad(cells, 1)
    east, west, north, south = pad[2:, 1:-1], pad[:-2, 1:-1], pad[1:-1, 2:], pad[1:-1, :-2]
    return cells & ((~east & ~west) | (~north & ~south))


def filled_runs(cells: np.ndarray) -> list[np.ndarray]:
    """The 4-connected components of filled cells, each as its [K, 2] cell coordinates."""
    labels = components(~cells)
    return [np.argwhere(labels == k) for k in range(int(labels.max()) + 1)]
