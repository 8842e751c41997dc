"""Tests of the pure kernels of ``sim.paths.geometry``: segment and hull tests, pruned mutual visibility."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import torch

import sim.paths.geometry as geo
from tests.sim.paths.reference import many_rect_map


def test_segment_kernel_grazing_and_crossing():
    rect = np.array([1.0, 1.0, 2.0, 2.0])
    p = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [1.5, 1.5], [0.0, 1.5], [3.0, 1.5], [1.0, 1.0]])
    q = np.array([[3.0, 1.0], [3.0, 3.0], [2.0, 0.0], [1.5, 1.5], [0.9, 1.5], [1.9, 1.5], [1.0, 2.0]])
    hit = geo.segment_hits_rect(p, q, rect)
    assert hit.tolist() == [False, True, False, True, False, True, False]
    assert geo.segment_hits_rect(torch.as_tensor(p), torch.as_tensor(q), torch.as_tensor(rect)).tolist() == hit.tolist()
    assert not geo.segment_hits_rect(p, q, np.array(geo.EMPTY_RECT)).any()


def test_cone_kernel_matches_shapely():
    rng = np.random.default_rng(0)
    n = 5000
    lo = rng.uniform(0, 10, (n, 2))
    boxes = np.concatenate([lo, lo + rng.uniform(0.1, 2, (n, 2))], 1)
    apex = rng.uniform(-2, 12, (n, 2))
    r0 = rng.uniform(0, 10, (n, 2))
    rects = np.concatenate([r0, r0 + rng.uniform(0.1, 3, (n, 2))], 1)
    corners = boxes[:, [0, 1, 0, 3, 2, 1, 2, 3]].reshape(n, 4, 2)
    hull = shapely.convex_hull(shapely.multipoints(np.concatenate([corners, apex[:, None]], 1)))
    want = shapely.intersects(hull, shapely.box(*rects.T))
    assert (geo.cone_hits_rect(boxes, apex, rects) == want).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mutual_visibility_equals_dense(seed):
    obstacles = many_rect_map(seed)
    rects = geo.config_rects(obstacles, 24, 24, 0.3)
    corners = geo.inflate(obstacles, 0.3)[:, [0, 1, 0, 3, 2, 1, 2, 3]].reshape(-1, 2)
    pts = np.concatenate([corners, np.random.default_rng(seed).uniform(0, 24, (60, 2))])
    want = geo.visible(pts[:, None], pts[None], rects)
    assert np.array_equal(geo.mutual_visibility(pts, rects, near=4, chunk=1 << 12), want)
