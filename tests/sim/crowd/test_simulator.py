"""Tests of the collision-free navigator (sim/crowd/): feasibility as properties, behaviour
in small scenes, API checks and determinism.

Feasibility is checked against references written independently of the navigator's kernels
(``sim/crowd/_navigator_kernel.py``): a numpy closed form for pairs and shapely's exact
segment-to-box distance for obstacles.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.crowd import CrowdState, NavigatorConfig, Simulator

R, VMAX, TOL = 0.3, 0.2, 1e-6


def state_of(positions, alive=None) -> CrowdState:
    p = torch.as_tensor(np.asarray(positions, dtype=np.float64))
    if p.ndim == 2:
        p = p.unsqueeze(0)
    a = torch.ones(p.shape[:2], dtype=torch.bool) if alive is None else torch.as_tensor(alive).reshape(p.shape[:2])
    return CrowdState(positions=p, velocities=torch.zeros_like(p), alive=a)


def toward(state: CrowdState, goals, speed=VMAX) -> torch.Tensor:
    """Straight-line-to-goal desired displacement, slowing down on arrival."""
    delta = torch.as_tensor(np.asarray(goals, dtype=np.float64)).reshape(state.positions.shape) - state.positions
    dist = delta.norm(dim=-1, keepdim=True)
    return delta * (torch.clamp(dist, max=speed) / dist.clamp_min(1e-12))


def assert_feasible_motion(before: CrowdState, after: CrowdState, width, height, rects) -> None:
    """Pairs ≥ 2r, walls and obstacles ≥ r along the straight motion, |v| ≤ v_max."""
    p0 = before.positions.numpy()
    d = (after.positions - before.positions).numpy()
    alive = before.alive.numpy()
    assert np.all(np.linalg.norm(d[alive], axis=-1) <= VMAX + 1e-9)
    for e in range(p0.shape[0]):
        idx = np.flatnonzero(alive[e])
        if len(idx) == 0:
            continue
        a, m = p0[e, idx], d[e, idx]
        if len(idx) > 1:
            dp = a[:, None] - a[None]
            dd = m[:, None] - m[None]
            g = np.clip(-(dp * dd).sum(-1) / np.maximum((dd * dd).sum(-1), 1e-300), 0, 1)
            dmin = np.linalg.norm(dp + g[..., None] * dd, axis=-1)
            np.fill_diagonal(dmin, np.inf)
            assert dmin.min() >= 2 * R - TOL, f"pair overlap {dmin.min()}"
        ends = a + m
        for q in (a, ends):
            assert q.min() >= R - TOL and (width - q[:, 0]).min() >= R - TOL and (height - q[:, 1]).min() >= R - TOL
        if len(rects):
            lines = shapely.linestrings(np.stack([a, ends + np.where(np.abs(m) > 0, 0, 1e-12)], 1))
            boxes = shapely.box(*np.asarray(rects, dtype=np.float64).T)
            dist = shapely.distance(lines[:, None], boxes[None])
            assert dist.min() >= R - TOL, f"obstacle clearance {dist.min()}"
            # The navigator keeps an L∞ clearance (square footprint, the planner's free space):
            # no motion enters a rectangle inflated by r - TOL with square corners.
            squares = shapely.box(*(np.asarray(rects, dtype=np.float64) + (R - TOL) * np.array([-1, -1, 1, 1])).T)
            assert not shapely.intersects(lines[:, None], squares[None]).any(), "L∞ obstacle clearance"


def random_feasible(rng, width, height, rects, n, attempts=400):
    """Rejection-sample up to n agents clear of each other, the walls and the rectangles."""
    squares = np.asarray(rects, dtype=np.float64).reshape(-1, 4) + R * np.array([-1, -1, 1, 1])
    boxes = shapely.box(*squares.T) if len(rects) else None
    pts = []
    for _ in range(attempts):
        if len(pts) == n:
            break
        q = rng.uniform([R, R], [width - R, height - R])
        if pts and np.min(np.linalg.norm(np.asarray(pts) - q, axis=1)) < 2 * R:
            continue
        if boxes is not None and shapely.intersects(shapely.points(q), boxes).any():
            continue
        pts.append(q)
    return np.asarray(pts).reshape(-1, 2)


def adversarial(state: CrowdState, rng, mode: int) -> torch.Tensor:
    p = state.positions
    if mode == 0:  # random, often longer than v_max
        return torch.as_tensor(rng.normal(0, 0.3, p.shape))
    if mode == 1:  # everybody at full speed into the crowd's centre
        return toward(state, p.mean(1, keepdim=True).expand_as(p).numpy() + 1e-3, VMAX)
    if mode == 2:  # straight at the nearest other agent
        dist = torch.cdist(p, p) + torch.eye(p.shape[1]) * 1e9
        j = dist.argmin(-1)
        target = torch.gather(p, 1, j.unsqueeze(-1).expand(-1, -1, 2))
        return 0.5 * (target - p)
    return torch.as_tensor(np.sign(rng.normal(size=p.shape)) * VMAX)  # diagonals into walls


@st.composite
def scenes(draw):
    width, height = draw(st.integers(4, 10)), draw(st.integers(4, 10))
    rects = []
    for _ in range(draw(st.integers(0, 5))):
        x0, y0 = draw(st.integers(0, width - 1)), draw(st.integers(0, height - 1))
        rects.append((x0, y0, draw(st.integers(x0 + 1, width)), draw(st.integers(y0 + 1, height))))
    return width, height, rects, draw(st.integers(0, 2**31 - 1)), draw(st.integers(1, 10))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(), st.sampled_from([0, 1, 2, 3]), st.booleans())
def test_feasible_for_any_desired_velocity(scene, mode, grid):
    width, height, rects, seed, n = scene
    rng = np.random.default_rng(seed)
    starts = [random_feasible(rng, width, height, rects, n) for _ in range(2)]
    k = min(len(s) for s in starts)
    if k == 0:
        return
    state = state_of(np.stack([s[:k] for s in starts]))
    alive = torch.as_tensor(rng.random(state.alive.shape) < 0.9)
    state = CrowdState(state.positions, state.velocities, alive)
    sim = Simulator(width, height, np.asarray(rects, dtype=np.float64).reshape(-1, 4),
                    NavigatorConfig(dense_max_agents=0 if grid else 256))
    for t in range(40):
        nxt = sim.step(state, adversarial(state, rng, (mode + t // 10) % 4))
        assert_feasible_motion(state, nxt, width, height, rects)
        pair, wall = sim.clearance(state, nxt)
        assert pair.min() >= 2 * R - TOL and wall.min() >= R - TOL
        state = nxt


def test_lone_agent_moves_exactly_as_desired():
    sim = Simulator(10, 10, np.zeros((0, 4)))
    s = state_of([[5.0, 5.0]])
    want = torch.tensor([[[0.12, -0.07]]], dtype=torch.float64)
    nxt = sim.step(s, want)
    assert torch.equal(nxt.velocities, want)
    assert torch.equal(nxt.positions, s.positions + want)


def test_desired_velocity_is_clipped_to_v_max():
    sim = Simulator(10, 10, np.zeros((0, 4)))
    nxt = sim.step(state_of([[5.0, 5.0]]), torch.tensor([[[3.0, 4.0]]], dtype=torch.float64))
    assert torch.allclose(nxt.velocities, torch.tensor([[[0.12, 0.16]]], dtype=torch.float64))


def test_agent_pushed_into_wall_stops_at_contact_and_slides():
    obstacles = np.array([[0, 0, 10, 2]], dtype=np.float64)  # floor at y = 2
    sim = Simulator(10, 10, obstacles)
    s = state_of([[1.0, 2.5]])
    want = torch.tensor([[[0.1, -0.15]]], dtype=torch.float64)
    for _ in range(20):
        s = sim.step(s, want)
    x, y = s.positions[0, 0].tolist()
    assert y == pytest.approx(2.3, abs=1e-9)  # in contact, not through
    assert x == pytest.approx(1.0 + 20 * 0.1, abs=1e-9)  # full tangential speed


def test_agent_slides_along_a_neighbour():
    sim = Simulator(10, 10, np.zeros((0, 4)))
    s = state_of([[5.0, 5.0], [5.0, 5.6]])
    # The upper agent pushes down-right into the still lower one: it must slide off sideways.
    want = torch.tensor([[[0.0, 0.0], [0.1, -0.1]]], dtype=torch.float64)
    nxt = sim.step(s, want)
    assert nxt.positions[0, 1, 0] > 5.0 + 0.05
    assert_feasible_motion(s, nxt, 10, 10, [])


def _walk_home(width, height, start, goals, steps):
    """Step agents toward their goals, checking every motion; returns (steps taken, agents not home)."""
    sim = Simulator(width, height, np.zeros((0, 4)))
    s = state_of(start)
    for t in range(steps):
        nxt = sim.step(s, toward(s, goals))
        assert_feasible_motion(s, nxt, width, height, [])
        s = nxt
        away = int(((s.positions[0] - torch.tensor(goals)).norm(dim=-1) >= 0.05).sum())
        if not away:
            break
    return t, away


def test_head_on_in_two_wide_corridor_pass():
    t, away = _walk_home(12, 2, [[1.0, 1.0], [11.0, 1.0]], [[11.0, 1.0], [1.0, 1.0]], 200)
    assert t < 199, f"{away} not passed"


def test_circle_swap_all_arrive():
    n, radius, c = 20, 4.0, 6.0
    ang = 2 * math.pi * np.arange(n) / n
    start = np.stack([c + radius * np.cos(ang), c + radius * np.sin(ang)], -1)
    t, away = _walk_home(12, 12, start, 2 * c - start, 600)
    assert t < 599, f"{away} not arrived"


def test_dead_slots_are_ignored():
    sim = Simulator(10, 10, np.zeros((0, 4)))
    # The dead slot sits right in the alive agent's path (and even holds NaN).
    pos = [[2.0, 5.0], [2.3, 5.0], [7.0, 5.0]]
    full = state_of(pos, alive=[True, False, True])
    full = CrowdState(full.positions.clone(), full.velocities, full.alive)
    full.positions[0, 1, 1] = float("nan")
    want = torch.tensor([[[0.2, 0.0], [-0.2, 0.0], [-0.2, 0.0]]], dtype=torch.float64)
    out = sim.step(full, want)
    alone = sim.step(state_of([pos[0], pos[2]]), want[:, [0, 2]])
    assert torch.allclose(out.positions[0, [0, 2]], alone.positions[0], atol=1e-12)
    assert torch.equal(out.velocities[0, 1], torch.zeros(2, dtype=torch.float64))
    assert out.positions[0, 1, 0] == 2.3 and torch.isnan(out.positions[0, 1, 1])


def test_batched_equals_per_environment_and_grid_equals_dense():
    rng = np.random.default_rng(3)
    rects = [(3, 3, 5, 4), (6, 0, 7, 5)]
    starts = [random_feasible(rng, 10, 10, rects, 30) for _ in range(3)]
    batch = state_of(np.stack([s[:25] for s in starts]))
    # Dead slots in some environments only: a slot dead in one must not touch another's result.
    alive = torch.as_tensor(rng.random(batch.alive.shape) < 0.6)
    alive[0] = True
    batch = CrowdState(batch.positions, batch.velocities, alive)
    want = torch.as_tensor(rng.normal(0, 0.2, batch.positions.shape))
    dense = Simulator(10, 10, np.asarray(rects, dtype=np.float64))
    grid = Simulator(10, 10, np.asarray(rects, dtype=np.float64), NavigatorConfig(dense_max_agents=0))
    out = dense.step(batch, want)
    for e in range(3):
        one = CrowdState(batch.positions[e:e + 1], batch.velocities[e:e + 1], batch.alive[e:e + 1])
        assert torch.equal(dense.step(one, want[e:e + 1]).positions, out.positions[e:e + 1])
        assert torch.equal(grid.step(one, want[e:e + 1]).positions, out.positions[e:e + 1])
    assert torch.equal(grid.step(batch, want).positions, out.positions)


def test_grid_equals_dense_for_a_large_crowd():
    """Above ``dense_max_agents`` the neighbours come from the uniform grid: same partners in the
    same order as the all-pairs scan, so the same bits, step after step, in a crowd dense
    enough that every agent has several partners and many are in contact."""
    rng = np.random.default_rng(8)
    rects = [(8, 8, 12, 16), (20, 2, 22, 9)]
    pts = random_feasible(rng, 30, 24, rects, 300, attempts=20000)
    assert len(pts) == 300
    state = state_of(np.stack([pts, pts[::-1]]))
    alive = torch.as_tensor(rng.random(state.alive.shape) < 0.9)
    state = CrowdState(state.positions, state.velocities, alive)
    obstacles = np.asarray(rects, dtype=np.float64)
    grid = Simulator(30, 24, obstacles)  # 300 > dense_max_agents = 256
    dense = Simulator(30, 24, obstacles, NavigatorConfig(dense_max_agents=300))
    s = state
    for t in range(15):
        want = adversarial(s, rng, t % 4)
        nxt = grid.step(s, want)
        assert torch.equal(nxt.positions, dense.step(s, want).positions)
        for a, b in zip(grid.clearance(s, nxt), dense.clearance(s, nxt)):
            assert torch.equal(a, b)
        assert_feasible_motion(s, nxt, 30, 24, rects)
        s = nxt


def test_deterministic():
    rng = np.random.default_rng(7)
    s0 = state_of(random_feasible(rng, 10, 10, [(4, 4, 6, 6)], 15))
    want = torch.as_tensor(rng.normal(0, 0.3, s0.positions.shape))
    runs = []
    for _ in range(2):
        sim, s = Simulator(10, 10, np.array([[4, 4, 6, 6]], dtype=np.float64)), s0
        for _ in range(30):
            s = sim.step(s, want)
        runs.append(s.positions)
    assert torch.equal(runs[0], runs[1])


def test_shapes_dtypes_and_devices_are_checked():
    sim = Simulator(10, 10, np.zeros((0, 4)))
    s = state_of([[5.0, 5.0], [6.0, 6.0]])
    with pytest.raises(AssertionError, match=r"desired must be \[E, N, 2\]"):
        sim.step(s, torch.zeros(1, 3, 2, dtype=torch.float64))
    with pytest.raises(AssertionError, match="desired must be float64"):
        sim.step(s, torch.zeros(1, 2, 2, dtype=torch.float32))
    with pytest.raises(AssertionError, match="alive must be bool"):
        sim.step(CrowdState(s.positions, s.velocities, s.alive.int()), torch.zeros_like(s.positions))
    with pytest.raises(AssertionError, match=r"positions must be \[E, N, 2\]"):
        sim.step(CrowdState(s.positions[0], s.velocities, s.alive), torch.zeros_like(s.positions))
    meta = CrowdState(s.positions.to("meta"), s.velocities.to("meta"), s.alive.to("meta"))
    with pytest.raises(AssertionError, match="positions is on meta, the simulator on cpu"):
        sim.step(meta, torch.zeros_like(meta.positions))


def test_non_cpu_device_is_refused():
    # The step is compiled CPU code: a simulator on another device could only fail later.
    with pytest.raises(ValueError, match="CPU"):
        Simulator(10, 10, np.zeros((0, 4)), device="meta")


def test_config_rejects_unknown_keys_and_bad_values():
    with pytest.raises(TypeError):
        NavigatorConfig(radius=0.3, speed=1.0)
    with pytest.raises(TypeError):
        NavigatorConfig(0.3)
    with pytest.raises(ValueError, match="radius"):
        NavigatorConfig(radius=0.0)


def test_clearance_reports_overlap():
    sim = Simulator(10, 10, np.array([[0, 0, 1, 10]], dtype=np.float64))
    pair, wall = sim.clearance(state_of([[1.2, 5.0], [1.7, 5.0]]))
    assert pair.item() == pytest.approx(0.5) and wall.item() == pytest.approx(0.2)
