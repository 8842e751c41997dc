"""A layout made into a scenario: obstacles, groups on sites, crowd, horizon; refusals (DESIGN §3, §8, §9)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.generator import FAMILIES, Ineligible, Layout, ScenarioConfig, generate, horizon_for, shortest_distances
from sim.generator.compose import generate_scenario
from sim.generator.grid import merge_rectangles
from sim.generator.groups import group_range, min_route
from sim.maps import parse_scenario

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def scenarios() -> list[dict]:
    out = []
    for family in sorted(FAMILIES):
        out += generate(family, 5, 6, "s", sizes=(12, 24))
        out += generate(family, 6, 2, "l", sizes=(48, 64), densities=(0.1, 0.2), agents=(160, 240))
    return out


def test_scenarios_validate_and_record_their_family(scenarios):
    for s in scenarios:
        spec = parse_scenario(s)
        assert spec.family in FAMILIES and s["name"].startswith(("s-", "l-")) and spec.family in s["name"]
        assert json.loads(json.dumps(s)) == s


def test_obstacles_are_few_even_rectangles_covering_filled_cells(scenarios):
    for s in scenarios:
        assert all(type(v) is int and v % 2 == 0 for rect in s["obstacles"] for v in rect)
        filled = np.zeros((s["width"], s["height"]), dtype=bool)
        for x0, y0, x1, y1 in s["obstacles"]:
            assert not filled[x0:x1, y0:y1].any()  # disjoint
            filled[x0:x1, y0:y1] = True
        assert len(s["obstacles"]) < filled.sum() // 4 or filled.sum() <= 8


def test_groups_start_and_end_at_distinct_block_centres_clear_of_walls(scenarios):
    for s in scenarios:
        points = [tuple(g[k]) for g in s["groups"] for k in ("start", "goal")]
        assert len(set(points)) == len(points), s["name"]
        assert all(x % 1 == 0.5 and y % 1 == 0.5 for x, y in points)  # clearance 0.5 >= radius in a free block
        lo, hi = group_range(s["width"], s["height"])
        assert 2 <= len(s["groups"]) <= hi


def test_crowd_scales_with_the_free_area(scenarios):
    small = [s["max_agents"] for s in scenarios if s["name"].startswith("s-")]
    large = [s["max_agents"] for s in scenarios if s["name"].startswith("l-")]
    assert all(20 <= a <= 240 for a in small) and all(160 <= a <= 240 for a in large)
    assert max(small) < min(large)


def test_horizon_leaves_every_group_time_to_arrive(scenarios):
    for s in scenarios:
        sd = shortest_distances(s["width"], s["height"], s["obstacles"], s["groups"], s["agent"]["radius"])
        assert np.isfinite(sd).all()
        assert s["horizon"] % 50 == 0 and 500 <= s["horizon"] <= 2000
        assert s["horizon"] - 2 * sd.max() / s["agent"]["v_max"] >= 100
        assert s["horizon"] == horizon_for(sd, s["max_agents"], 0.3, 0.2)


def test_routes_are_long_enough(scenarios):
    from sim.generator.grid import hop_distances
    from sim.generator.roads_v1 import cell_grid

    for s in scenarios:
        blocks = np.kron(cell_grid(s), np.ones((2, 2), dtype=bool))
        for g in s["groups"]:
            start, goal = (tuple(int(v) for v in g[k]) for k in ("start", "goal"))
            assert hop_distances(blocks, start)[goal[1], goal[0]] >= min_route(s["width"], s["height"])


def test_horizon_rule():
    assert horizon_for(np.array([10.0, 20.0]), 40, 0.3, 0.2) == 500  # small maps keep v1's 500
    assert horizon_for(np.array([60.0, 5.0]), 40, 0.3, 0.2) == 700  # 600 + 100 slack
    assert horizon_for(np.array([61.0, 5.0]), 40, 0.3, 0.2) == 750  # rounded up to 50
    assert horizon_for(np.array([60.0, 5.0]), 240, 0.3, 0.2) == 1000  # 120 agents a group take 360 steps to leave
    with pytest.raises(Ineligible, match=r"groups\[1\].*cap of 2000"):
        horizon_for(np.array([10.0, 200.0]), 40, 0.3, 0.2)
    with pytest.raises(Ineligible, match=r"groups\[0\].*unreachable"):
        horizon_for(np.array([np.inf, 1.0]), 40, 0.3, 0.2)


def _serpentine(n: int) -> Layout:
    """One corridor snaking through an n×n-cell map: its ends are about n²/2 cells apart."""
    cells = np.zeros((n, n), dtype=bool)  # [x, y]
    for b in range(0, n, 2):
        cells[:, b] = True
        if b + 1 < n:
            cells[n - 1 if b % 4 == 0 else 0, b + 1] = True
    ends = np.array([[0, 0], [n - 1 if (n - 1) % 4 == 0 else 0, n - 1]])
    return Layout(cells=cells, sites=ends, kinds=("wall", "wall"))


def test_a_scenario_whose_group_cannot_be_eligible_is_refused():
    snake = _serpentine(24)
    data = {"version": 1, "name": "snake", "width": 48, "height": 48,
            "obstacles": merge_rectangles(~snake.cells.T),
            "groups": [{"start": [0.5, 0.5], "goal": [0.5, 46.5]}]}
    sd = shortest_distances(48, 48, data["obstacles"], data["groups"], 0.3)
    assert sd[0] > 400  # about 12 rows of 46 blocks
    with pytest.raises(Ineligible, match="cap"):
        horizon_for(sd, 40, 0.3, 0.2)

    # The generator redraws such layouts; a family that draws nothing else is refused outright.
    def only_snakes(rng, width, height):
        return snake

    with pytest.raises(RuntimeError, match="no valid 48x48 scenario.*(cap|sites)"):
        generate_scenario(np.random.default_rng(0), "snake", only_snakes, "x", sizes=(48, 48),
                          densities=(0.1, 0.1), agents=(20, 240), config=ScenarioConfig(max_attempts=3))


def test_disconnected_layouts_are_redrawn_and_wrong_shapes_refused():
    cells = np.zeros((6, 6), dtype=bool)
    cells[0, :] = cells[5, :] = True
    split = Layout(cells=cells, sites=np.array([[0, 0], [0, 5], [5, 0], [5, 5]]), kinds=("a", "b", "a", "b"))
    with pytest.raises(RuntimeError, match="not one component"):
        generate_scenario(np.random.default_rng(0), "split", lambda *_: split, "x", sizes=(12, 12),
                          densities=(0.2, 0.2), agents=(20, 240), config=ScenarioConfig(max_attempts=2))
    with pytest.raises(ValueError, match="shape"):
        generate_scenario(np.random.default_rng(0), "split", lambda *_: split, "x", sizes=(14, 14),
                          densities=(0.2, 0.2), agents=(20, 240))


def test_same_seed_identical_across_processes():
    # Another string-hash seed in the child would expose any use of hash() or set order.
    code = ("import json; from sim.generator import FAMILIES, generate; "
            "print(json.dumps([generate(f, 3, 2, 'p', sizes=(12, 40)) for f in sorted(FAMILIES)]))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, text=True,
                         capture_output=True, env={"PYTHONHASHSEED": "123"}).stdout
    assert json.loads(out) == [generate(f, 3, 2, "p", sizes=(12, 40)) for f in sorted(FAMILIES)]


def test_scenario_i_depends_on_seed_family_and_index_only():
    assert generate("rings", 4, 3, "r")[1:] == generate("rings", 4, 2, "r", start=1)
    assert generate("rings", 4, 1, "r") != generate("rings", 5, 1, "r")
    assert [s["name"] for s in generate("corridors", 4, 2, "c", start=7)] == ["c-007-corridors", "c-008-corridors"]
    with pytest.raises(ValueError, match="unknown family"):
        generate("castles", 1, 1, "x")
    with pytest.raises(ValueError, match="even"):
        generate("roads", 1, 1, "x", sizes=(13, 20))
    with pytest.raises(ValueError, match="densities"):
        generate("roads", 1, 1, "x", densities=(0.3, 0.1))
    with pytest.raises(ValueError, match="agents"):
        generate("roads", 1, 1, "x", agents=(0, 10))
