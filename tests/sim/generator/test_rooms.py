"""Family ``rooms``: rooms joined by one-cell doors (sim.generator.rooms)."""

import numpy as np
import pytest

from sim.blocks import components
from sim.generator import rooms
from tests.sim.generator._family_checks import openings


def test_different_seeds_differ():
    first, second = (rooms.layout(np.random.default_rng(s), 32, 32) for s in (1, 2))
    assert first.cells.tobytes() != second.cells.tobytes()


def test_doors_are_one_cell_bottlenecks_beside_door_sites():
    for seed in range(10):
        layout = rooms.layout(np.random.default_rng(seed), 32, 24)
        assert set(layout.kinds) == {"room", "door"}
        door = openings(layout.cells)
        for (a, b), kind in zip(layout.sites.tolist(), layout.kinds):
            if kind == "door":
                beside = [(a + 1, b), (a - 1, b), (a, b + 1), (a, b - 1)]
                assert any(0 <= x < door.shape[0] and 0 <= y < door.shape[1] and door[x, y] for x, y in beside)


def test_some_doors_close_a_loop():
    # Flows can choose: on most floors some door can be shut and every room is still reachable.
    looped = 0
    for seed in range(10):
        layout = rooms.layout(np.random.default_rng(seed), 40, 40)
        doors = np.argwhere(openings(layout.cells))
        for a, b in doors:
            shut = layout.cells.copy()
            shut[a, b] = False
            if components(shut).max() == 0:
                looped += 1
                break
    assert looped >= 7


def test_rooms_scale_with_the_map():
    counts = [sum(k == "door" for k in rooms.layout(np.random.default_rng(s), side, side).kinds)
              for side in (16, 64) for s in range(4)]
    assert np.mean(counts[4:]) > 3 * np.mean(counts[:4])


def test_odd_sides_are_refused():
    with pytest.raises(ValueError, match="even"):
        rooms.layout(np.random.default_rng(0), 13, 12)
