"""Tests of the traced visibility (``sim.paths.trace``) and its compiled sweep."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.paths import VisibilityGraph
from tests.sim.paths.reference import TABLE_MAPS


@pytest.mark.parametrize("name", ["many_rects_0", "manhattan"])
def test_trace_does_not_depend_on_its_buffer_sizes(name):
    """Window buffers of one row are short at once: the kernel grows them and traces the target again."""
    import dataclasses

    import sim.paths.trace as vis
    from sim.paths.cells import points_per_block
    from sim.paths.tables import _TRACE

    size, obstacles = TABLE_MAPS[name]
    graph = VisibilityGraph.build(size, size, obstacles, 0.3)
    b = graph.blocks
    for targets, points in ((b.grid.centres, None), (graph.vertices, graph.vertices)):  # cells; cells and points
        pts = None if points is None else points_per_block(points / _TRACE, b._tw, b._th)
        args = (b._tw, b._th, targets / _TRACE, b.is_free(targets), b._pieces, b._cells, b.cell_count, pts,
                points is not None)
        small, usual = vis.trace(*args, rows=1), vis.trace(*args)
        assert len(usual.group) and (points is None or len(usual.point))
        for field in dataclasses.fields(vis.Traced):
            assert np.array_equal(getattr(small, field.name), getattr(usual, field.name)), field.name


def _sweep_reference(windows, blockers):
    """Windows minus blockers on the elementary segments between all end positions, then merged."""
    pos = sorted({p for w in windows for p in w[:2]} | {p for bl in blockers for p in bl})
    hard = {p: any(p in bl for bl in blockers) or any((w[0] == p and w[2]) or (w[1] == p and w[3]) for w in windows)
            for p in pos}
    out = []
    for lo, hi in zip(pos[:-1], pos[1:]):
        if (any(w[0] <= lo and hi <= w[1] for w in windows)
                and not any(bl[0] <= lo and hi <= bl[1] and bl[0] < bl[1] for bl in blockers)):
            if out and out[-1][1] == lo:
                out[-1] = (out[-1][0], hi, out[-1][2], hard[hi])
            else:
                out.append((lo, hi, hard[lo], hard[hi]))
    return out


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(0, 12), min_size=2, max_size=8, unique=True), st.lists(st.booleans(), min_size=8,
       max_size=8), st.lists(st.tuples(st.integers(0, 12), st.integers(0, 12)), max_size=5))
def test_sweep_is_the_set_difference(ends, flags, blockers):
    """``_sweep``: pieces, merging and which ends are hard, against a direct elementary-segment version."""
    from sim.paths._trace_kernel import _BLOCKER, _sweep

    ends = sorted(ends)[:len(ends) // 2 * 2]
    windows = [(ends[i] / 8, ends[i + 1] / 8, flags[i], flags[i + 1]) for i in range(0, len(ends), 2)]
    blockers = [(min(a, b) / 8, max(a, b) / 8) for a, b in blockers]
    rows = [(w[0], 1.0, float(w[2])) for w in windows] + [(w[1], -1.0, float(w[3])) for w in windows]
    rows += [(lo, _BLOCKER, 1.0) for lo, _ in blockers] + [(hi, -_BLOCKER, 1.0) for _, hi in blockers]
    ev = np.zeros((len(rows), 4))
    ev[:, :3] = np.array(rows)[np.random.default_rng(len(rows)).permutation(len(rows))]  # any order in
    n = _sweep(ev, len(rows))
    got = [(lo, hi, bool(lh), bool(hh)) for lo, hi, lh, hh in ev[:n]]
    assert got == _sweep_reference(windows, blockers)
