"""Tests of the v1 road-map generator, family roads_v1 (DESIGN §3, §5, §9)."""

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.generator import (GeneratorConfig, cell_grid, check_scenario, generate_scenario,
                           generate_set)

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def scenarios() -> list[dict]:
    return generate_set(11, 50, "a") + generate_set(12, 50, "b")


def cell_classes(free: np.ndarray) -> dict[str, np.ndarray]:
    """Masks of the cell kinds of DESIGN §5, plus the junction sub-kinds by degree."""
    pad = np.pad(free, 1)
    east, west, north, south = pad[1:-1, 2:], pad[1:-1, :-2], pad[2:, 1:-1], pad[:-2, 1:-1]
    degree = east.astype(int) + west + north + south
    horizontal = free & east & west & ~north & ~south
    vertical = free & north & south & ~east & ~west
    return {"horizontal": horizontal, "vertical": vertical,
            "dead_end": free & (degree == 1), "tee": free & (degree == 3),
            "crossing": free & (degree == 4)}


def cell_of(point: list) -> tuple[int, int]:
    return int(point[0]) // 2, int(point[1]) // 2


def test_same_seed_gives_identical_sets():
    assert generate_set(5, 6, "s") == generate_set(5, 6, "s")


def test_different_seeds_give_different_sets():
    first, second = generate_set(5, 6, "s"), generate_set(6, 6, "s")
    assert all(a != b for a, b in zip(first, second))


def test_scenario_does_not_depend_on_count():
    short, long = generate_set(9, 3, "c"), generate_set(9, 10, "c")
    assert long[:3] == short
    assert [s["name"] for s in long[:3]] == ["c-000", "c-001", "c-002"]


def test_same_seed_identical_across_processes():
    # A different string-hash seed in the child would expose any use of hash() or sets.
    code = ("import json; from sim.generator import generate_set; "
            "print(json.dumps(generate_set(3, 4, 'p')))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, text=True,
                         capture_output=True, env={"PYTHONHASHSEED": "123"}).stdout
    assert json.loads(out) == generate_set(3, 4, "p")


def test_scenario_is_plain_json(scenarios):
    for s in scenarios:
        assert json.loads(json.dumps(s)) == s
        assert s["version"] == 1 and s["max_agents"] == 40 and s["horizon"] == 500
        assert s["agent"] == {"radius": 0.3, "v_max": 0.2}
        assert all("count" not in g for g in s["groups"])


def test_every_scenario_is_a_valid_road_map(scenarios):
    for s in scenarios:
        check_scenario(s)


def test_obstacles_cover_exactly_the_filled_cells_without_overlap(scenarios):
    for s in scenarios:
        free = cell_grid(s)
        area = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in s["obstacles"])
        assert area == 4 * int((~free).sum()), s["name"]
        # Merged rectangles, not one per cell.
        assert len(s["obstacles"]) < int((~free).sum()) or (~free).sum() <= 2


def test_starts_are_clear_of_obstacles_and_boundary(scenarios):
    for s in scenarios:
        r = s["agent"]["radius"]
        for g in s["groups"]:
            x, y = g["start"]
            assert r <= x <= s["width"] - r and r <= y <= s["height"] - r
            for x0, y0, x1, y1 in s["obstacles"]:
                gap = np.hypot(max(x0 - x, 0, x - x1), max(y0 - y, 0, y - y1))
                assert gap >= r, (s["name"], g)


def test_starts_distinct_and_apart_from_goals(scenarios):
    for s in scenarios:
        starts = [tuple(g["start"]) for g in s["groups"]]
        goals = {tuple(g["goal"]) for g in s["groups"]}
        assert len(set(starts)) == len(starts) and not goals & set(starts)


def test_every_scenario_has_an_opposing_pair(scenarios):
    for s in scenarios:
        ends = [(cell_of(g["start"]), cell_of(g["goal"])) for g in s["groups"]]
        assert any((b, a) in ends[:i] + ends[i + 1:] for i, (a, b) in enumerate(ends)), s["name"]


def test_variety_of_cells_sizes_and_groups(scenarios):
    totals = {k: 0 for k in ("horizontal", "vertical", "dead_end", "tee", "crossing")}
    for s in scenarios[:50]:
        for kind, mask in cell_classes(cell_grid(s)).items():
            totals[kind] += int(mask.sum())
    assert all(count > 0 for count in totals.values()), totals
    sides = [s[k] for s in scenarios[:50] for k in ("width", "height")]
    assert min(sides) <= 14 and max(sides) >= 30
    assert {len(s["groups"]) for s in scenarios} == set(range(2, 9))


def test_plazas_are_rare(scenarios):
    def has_plaza(free):
        return bool((free[1:, 1:] & free[:-1, 1:] & free[1:, :-1] & free[:-1, :-1]).any())
    share = np.mean([has_plaza(cell_grid(s)) for s in scenarios])
    assert 0 < share <= 0.25


def test_config_narrows_sizes_and_groups():
    config = GeneratorConfig(min_size=12, max_size=12, min_groups=2, max_groups=3)
    for s in generate_set(1, 10, "n", config):
        check_scenario(s, config)
        assert s["width"] == s["height"] == 12 and 2 <= len(s["groups"]) <= 3


def test_config_rejects_bad_values():
    with pytest.raises(ValueError):
        GeneratorConfig(min_size=13)
    with pytest.raises(ValueError):
        GeneratorConfig(min_groups=5, max_groups=4)
    with pytest.raises(TypeError):
        GeneratorConfig(colour="red")


def test_cell_grid_marks_obstacle_cells():
    s = {"width": 8, "height": 6, "obstacles": [[2, 0, 6, 2], [0, 4, 2, 6]]}
    expected = np.array([[1, 0, 0, 1], [1, 1, 1, 1], [0, 1, 1, 1]], dtype=bool)
    assert np.array_equal(cell_grid(s), expected)


@pytest.mark.parametrize("edit, message", [
    (lambda s: s["obstacles"].append([1, 0, 2, 2]), "even"),
    (lambda s: s["obstacles"].append([0, 0, 0, 2]), "empty"),
    (lambda s: s["obstacles"].append([0, 0, 2, s["height"] + 2]), "outside"),
    (lambda s: s["groups"][1].update(start=s["groups"][0]["start"]), "same block"),
    (lambda s: s["groups"][1].update(start=s["groups"][0]["goal"]), "goal"),
    (lambda s: s["groups"][0].update(start=[0.25, 0.5]), "block centre"),
    (lambda s: s["groups"].clear(), "groups"),
])
def test_check_scenario_rejects_broken_scenarios(edit, message):
    s = copy.deepcopy(generate_set(2, 1, "x")[0])
    edit(s)
    with pytest.raises(ValueError, match=message):
        check_scenario(s)


def test_check_scenario_rejects_pockets_short_routes_and_blocked_starts():
    base = {"version": 1, "name": "m", "width": 12, "height": 12, "groups": [],
            "obstacles": [[2, 2, 10, 10]]}
    a, b = {"start": [0.5, 0.5], "goal": [11.5, 11.5]}, {"start": [10.5, 11.5], "goal": [1.5, 0.5]}
    ok = dict(base, groups=[a, b])
    check_scenario(ok)
    with pytest.raises(ValueError, match="connected"):
        check_scenario(dict(ok, obstacles=[[2, 2, 10, 10], [2, 0, 4, 2], [2, 10, 4, 12]]))
    with pytest.raises(ValueError, match="route"):
        check_scenario(dict(ok, groups=[dict(a, goal=[4.5, 0.5]), b]))
    with pytest.raises(ValueError, match="free block"):
        check_scenario(dict(ok, groups=[dict(a, start=[5.5, 5.5]), b]))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_invariants_hold_for_any_seed(seed):
    s = generate_scenario(np.random.default_rng(seed), "h")
    check_scenario(s)
    free = cell_grid(s)
    assert free.shape == (s["height"] // 2, s["width"] // 2)
    # Every group goal is a block centre in a free cell, so its cell can be classified.
    assert all(free[cell_of(g["goal"])[::-1]] for g in s["groups"])
