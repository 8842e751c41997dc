"""Family ``halls``: open halls with pillars, partitions and entrances (sim.generator.halls)."""

import numpy as np

from sim.generator import halls
from tests.sim.generator._family_checks import filled_runs


def test_halls_are_open_and_pillars_stand_alone():
    pillars = []
    for seed in range(10):
        layout = halls.layout(np.random.default_rng(seed), 48, 40)
        assert layout.cells.mean() > 0.6
        filled = np.pad(~layout.cells, 1)
        singles = [run[0] for run in filled_runs(layout.cells) if len(run) == 1]
        for a, b in singles:
            # Nothing else filled in its 3×3 neighbourhood: a passage of at least one cell all round.
            assert filled[a:a + 3, b:b + 3].sum() == 1
        pillars.append(len(singles))
    assert min(pillars) > 0 and len(set(pillars)) > 3


def test_entrances_at_the_edge_and_wall_sites_beside_walls():
    for seed in range(10):
        layout = halls.layout(np.random.default_rng(seed), 32, 24)
        cw, ch = layout.cells.shape
        assert set(layout.kinds) == {"wall", "entrance"}
        assert sum(k == "entrance" for k in layout.kinds) >= 2
        filled = np.pad(~layout.cells, 1, constant_values=True)
        for (a, b), kind in zip(layout.sites.tolist(), layout.kinds):
            if kind == "entrance":
                assert a in (0, cw - 1) or b in (0, ch - 1)
            else:
                assert filled[a + 1, b + 2] or filled[a + 1, b] or filled[a + 2, b + 1] or filled[a, b + 1]
