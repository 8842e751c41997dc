"""Family ``aisles``: racks and aisles of a warehouse (sim.generator.aisles)."""

import numpy as np

from sim.generator import aisles
from tests.sim.generator._family_checks import filled_runs


def test_racks_are_parallel_one_cell_rows_in_both_orientations():
    seen = set()
    for seed in range(12):
        layout = aisles.layout(np.random.default_rng(seed), 40, 32)
        # Each rack segment is one cell thick; all of a floor's racks run the same way.
        thin = {int(np.argmin(np.ptp(run, axis=0))) for run in filled_runs(layout.cells)
                if np.ptp(run, axis=0).min() == 0 and np.ptp(run, axis=0).max() > 0}
        assert all(np.ptp(run, axis=0).min() == 0 for run in filled_runs(layout.cells))
        assert len(thin) == 1
        seen |= thin
    assert seen == {0, 1}


def test_bays_face_racks_and_stations_stand_by_the_wall():
    for seed in range(10):
        layout = aisles.layout(np.random.default_rng(seed), 36, 28)
        cw, ch = layout.cells.shape
        assert set(layout.kinds) == {"bay", "station"}
        filled = np.pad(~layout.cells, 1)
        for (a, b), kind in zip(layout.sites.tolist(), layout.kinds):
            if kind == "bay":
                assert filled[a + 1, b + 2] or filled[a + 1, b] or filled[a + 2, b + 1] or filled[a, b + 1]
            else:
                assert a in (0, cw - 1) or b in (0, ch - 1)


def test_cross_aisles_vary():
    # The number of openings through the racks (cross aisles) differs between floors.
    counts = {len(filled_runs(aisles.layout(np.random.default_rng(s), 64, 64).cells)) for s in range(8)}
    assert len(counts) >= 3
