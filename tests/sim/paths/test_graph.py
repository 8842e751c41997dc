"""Tests of ``sim.paths.VisibilityGraph`` against an independent shapely + networkx reference."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sim.paths.geometry as geo
from sim.paths import VisibilityGraph
from tests.sim.paths.reference import MAPS, TABLE_MAPS, Reference


def _pairs(ref: Reference, width: int, height: int, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, [width, height], (8 * n, 2))
    pts = pts[ref.is_free(pts)]
    assert len(pts) >= 2 * n
    return pts[:n], pts[n:2 * n]


@pytest.fixture(scope="module", params=[0.3, 0.0], ids=["r0.3", "r0"])
def radius(request):
    return request.param


@pytest.mark.parametrize("name", list(MAPS))
def test_matches_reference(name, radius):
    width, height, obstacles = MAPS[name]
    graph = VisibilityGraph.build(width, height, np.array(obstacles, dtype=float), radius)
    ref = Reference(width, height, obstacles, radius)
    x, g = _pairs(ref, width, height, 1000, seed=len(name))
    assert graph.is_free(x).all() and graph.is_free(g).all()
    # A few distinct goals exercise the cached per-goal rows; every pair is also checked densely.
    goals = g[:6][np.random.default_rng(0).integers(0, 6, len(x))]
    want = ref.sd(x, goals)
    np.testing.assert_allclose(graph.distance(x, goals), want, rtol=1e-6)
    got = graph.sd(torch.as_tensor(x), torch.as_tensor(graph.add_goals(goals))).numpy()
    np.testing.assert_allclose(got, want, rtol=1e-6)
    np.testing.assert_allclose(graph.distance(x, g), ref.sd(x, g), rtol=1e-6)


def test_sp_points_along_a_clear_path(radius):
    width, height, obstacles = MAPS["manhattan"]
    graph = VisibilityGraph.build(width, height, np.array(obstacles, dtype=float), radius)
    ref = Reference(width, height, obstacles, radius)
    x, g = _pairs(ref, width, height, 400, seed=7)
    goals = g[:5][np.arange(len(x)) % 5]
    ids = torch.as_tensor(graph.add_goals(goals))
    xt = torch.as_tensor(x)
    v = graph.sp(xt, ids, 0.2).numpy()
    sd, wp = (a.numpy() for a in graph.route(xt, ids))
    speed = np.linalg.norm(v, axis=-1)
    assert (speed <= 0.2 + 1e-12).all()
    np.testing.assert_allclose(speed, np.minimum(0.2, sd), rtol=1e-9)
    assert ref.covers_segments(x, x + 1e-3 * v).all()
    assert ref.covers_segments(x, wp).all()
    # The waypoint lies on a shortest path: SD(x) = |x - w| + SD(w).
    np.testing.assert_allclose(np.linalg.norm(wp - x, axis=-1) + graph.distance(wp, goals), sd, rtol=1e-9)


def test_following_sp_reaches_the_goal():
    width, height, obstacles = MAPS["manhattan"]
    graph = VisibilityGraph.build(width, height, np.array(obstacles, dtype=float), 0.3)
    ref = Reference(width, height, obstacles, 0.3)
    start = np.array([[0.5, 0.5], [16.5, 0.4], [6.0, 6.0], [1.0, 16.0]])
    goal = np.array([[16.5, 16.5], [0.5, 16.0], [11.5, 11.4], [16.0, 1.0]])
    ids = torch.as_tensor(graph.add_goals(goal))
    x = torch.as_tensor(start)
    shortest = graph.distance(start, goal)
    travelled, segments = np.zeros(len(x)), []
    for _ in range(int(shortest.max() / 0.2) + 20):
        v = graph.sp(x, ids, 0.2)
        segments.append((x.numpy(), (x + v).numpy()))
        travelled += torch.linalg.vector_norm(v, dim=-1).numpy()
        x = x + v
    p, q = (np.concatenate(s) for s in zip(*segments))
    assert ref.covers_segments(p, q).all()
    np.testing.assert_allclose(x.numpy(), goal, atol=1e-9)
    # Agents keep full speed past corners, so they overshoot a little; never beat SD.
    assert (travelled >= shortest - 1e-9).all() and (travelled <= shortest + 0.5).all()


def test_unreachable_and_blocked_points_give_inf():
    obstacles = np.array([[5, 0, 6, 10], [1, 1, 3, 3]], dtype=float)
    graph = VisibilityGraph.build(10, 10, obstacles, 0.3)
    x = np.array([[2.0, 5.0], [2.0, 2.0], [0.8, 2.0], [0.1, 5.0], [-1.0, 5.0], [np.nan, 5.0], [2.0, 5.0]])
    g = np.array([[8.0, 5.0], [4.0, 5.0], [4.0, 5.0], [4.0, 5.0], [4.0, 5.0], [4.0, 5.0], [2.0, 2.0]])
    assert np.isinf(graph.distance(x, g)).all()
    ids = torch.as_tensor(graph.add_goals(g))
    assert torch.isinf(graph.sd(torch.as_tensor(x), ids)).all()
    assert (graph.sp(torch.as_tensor(x), ids, 0.2) == 0).all()
    here = torch.tensor([[4.0, 5.0]])
    at_goal = torch.as_tensor(graph.add_goals(here.numpy()))
    assert graph.sd(here, at_goal).item() == 0 and (graph.sp(here, at_goal, 0.2) == 0).all()


def test_batched_shapes_match_flat_and_ids_are_cached():
    width, height, obstacles = MAPS["touching_buildings"]
    graph = VisibilityGraph.build(width, height, np.array(obstacles, dtype=float))
    rng = np.random.default_rng(3)
    x = torch.as_tensor(rng.uniform(0, 12, (4, 30, 2)))
    goals = np.array([[1.0, 1.0], [11.0, 11.0], [10.0, 1.0]])
    ids = graph.add_goals(goals)
    assert (graph.add_goals(goals[::-1]) == ids[::-1]).all() and len(graph.goals) == 3
    gid = torch.as_tensor(ids[rng.integers(0, 3, (4, 30))])
    sd, v = graph.sd(x, gid), graph.sp(x, gid, 0.2)
    assert sd.shape == (4, 30) and v.shape == (4, 30, 2)
    assert torch.equal(sd.reshape(-1), graph.sd(x.reshape(-1, 2), gid.reshape(-1)))
    assert torch.equal(v.reshape(-1, 2), graph.sp(x.reshape(-1, 2), gid.reshape(-1), 0.2))
    with pytest.raises(ValueError):
        graph.sd(x, gid[:, :3])


def test_points_outside_free_blocks_use_the_exact_fallback():
    obstacles = np.array([[3, 3, 5, 5]], dtype=float)
    graph = VisibilityGraph.build(8, 8, obstacles, 0.0)
    # On an obstacle edge (block (3, 4) is occupied), on the map's far edge, at a corner.
    x = np.array([[3.0, 4.0], [4.0, 3.0], [8.0, 4.0], [3.0, 3.0], [4.0, 5.0]])
    g = np.array([[6.0, 4.0], [4.0, 7.0], [1.0, 4.0], [5.0, 5.0], [4.0, 0.5]])
    ref = Reference(8, 8, obstacles, 0.0)
    want = ref.sd(x, g)
    assert np.isfinite(want).all()
    np.testing.assert_allclose(graph.distance(x, g), want, rtol=1e-9)
    got = graph.sd(torch.as_tensor(x), torch.as_tensor(graph.add_goals(g))).numpy()
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_agent_on_a_vertex_heads_for_the_next_one():
    graph = VisibilityGraph.build(10, 10, np.array([[3.0, 3.0, 7.0, 7.0]]))
    x = torch.tensor([[2.7, 2.7]], dtype=torch.float64)
    ids = torch.as_tensor(graph.add_goals(np.array([[8.0, 8.0]])))
    v = graph.sp(x, ids, 0.2)
    assert torch.linalg.vector_norm(v).item() == pytest.approx(0.2)
    sd, wp = graph.route(x, ids)
    assert sd.item() == pytest.approx(4.6 + np.hypot(5.3, 0.7), rel=1e-12)
    assert wp.tolist() in ([[2.7, 7.3]], [[7.3, 2.7]])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    rects=st.lists(st.tuples(st.integers(0, 7), st.integers(0, 7), st.integers(1, 3), st.integers(1, 3)),
                   min_size=1, max_size=5),
    radius=st.sampled_from([0.0, 0.3, 0.5]),
    seed=st.integers(0, 2**16),
)
def test_random_maps_match_reference(rects, radius, seed):
    obstacles = np.array([[x, y, min(8, x + w), min(8, y + h)] for x, y, w, h in rects], dtype=float)
    ref = Reference(8, 8, obstacles, radius)
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 8, (600, 2))
    pts = pts[ref.is_free(pts)]
    half = len(pts) // 2
    if half == 0:
        return
    x, g = pts[:half], pts[half:2 * half]
    graph = VisibilityGraph.build(8, 8, obstacles, radius)
    want = ref.sd(x, g)
    np.testing.assert_allclose(graph.distance(x, g), want, rtol=1e-6)
    got = graph.sd(torch.as_tensor(x), torch.as_tensor(graph.add_goals(g))).numpy()
    np.testing.assert_allclose(got, want, rtol=1e-6)


def test_goal_distances_equal_all_pairs_dijkstra():
    """Per-goal Dijkstra equals the old all-pairs vertex distances combined with the goal's view."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    size, obstacles = TABLE_MAPS["many_rects_0"]
    graph = VisibilityGraph.build(size, size, obstacles, 0.3)
    vis = geo.mutual_visibility(graph.vertices, graph.rects)
    length = np.linalg.norm(graph.vertices[:, None] - graph.vertices[None], axis=-1)
    all_pairs = shortest_path(csr_matrix(np.where(vis, length, 0.0)), directed=False)
    goals = np.random.default_rng(2).uniform(0, size, (20, 2))
    to_goal = graph._dist_to_targets(goals)
    want = (all_pairs[None] + to_goal[:, None]).min(-1)
    want[~graph.is_free(goals)] = np.inf
    np.testing.assert_allclose(graph._goal_distances(goals), want, rtol=1e-12)
