"""Every shipped scenario file: discovered, validated, regenerable from the manifest, sets kept apart and scoring."""

from pathlib import Path

import numpy as np
import pytest
import torch

from sim.episode import Episode
from sim.generator import V1, build_sets, load_manifest
from sim.maps import Scenario, dumps, load, parse_scenario
from sim.metrics import eligible
from sim.rules import BaselinePolicy
from sim.world import World

ROOT = Path(__file__).resolve().parents[2] / "scenarios"
MANIFEST = load_manifest(ROOT / "sets.json")
SETS = {spec.name: spec for spec in MANIFEST.sets}
V2 = sorted(name for name, spec in SETS.items() if all(p.family != V1 for p in spec.parts))
FILES = sorted(ROOT.glob("*/*.json"))
V2_FILES = [p for p in FILES if p.parent.name in V2]
LARGE = (48, 64)


def _key(path):
    spec = load(path)
    return spec.width, spec.height, tuple(sorted(spec.obstacles))


def test_every_set_folder_is_in_the_manifest():
    folders = {p.name for p in ROOT.iterdir() if p.is_dir()} - {"examples"}
    assert folders == set(SETS)
    assert {"il_train", "rl_train", "validation", "test", "il_train_v1", "rl_train_v1", "test_v1"} <= set(SETS)


@pytest.mark.parametrize("path", FILES, ids=[f"{p.parent.name}/{p.stem}" for p in FILES])
def test_every_shipped_scenario_validates(path):
    spec = load(path)
    assert isinstance(spec, Scenario)
    assert spec.name == path.stem
    assert spec.family is not None or path.parent.name == "examples"  # every generated scenario records its family
    assert dumps(spec).encode("utf-8") == path.read_bytes()  # canonical form, so regeneration compares bytes


@pytest.fixture(scope="module")
def regenerated() -> dict[str, list[dict]]:
    return build_sets(MANIFEST, sorted(SETS))  # all of them: about 10 s on one core


@pytest.mark.parametrize("name", sorted(SETS))
def test_sets_regenerate_exactly_from_the_manifest(name, regenerated):
    expected = {}
    for data in regenerated[name]:
        spec = parse_scenario(data)
        expected[f"{spec.name}.json"] = dumps(spec).encode("utf-8")  # as save writes it
    folder = ROOT / name
    assert sorted(p.name for p in folder.glob("*.json")) == sorted(expected)  # no stale or missing file
    for file, content in expected.items():
        assert (folder / file).read_bytes() == content, file


@pytest.mark.parametrize("held, train", [(("validation", "test"), ("il_train", "rl_train")),
                                         (("test_v1",), ("il_train_v1", "rl_train_v1")),
                                         (("test",), ("validation",))])
def test_held_out_maps_never_seen_in_training(held, train):
    seen = {_key(p) for s in train for p in (ROOT / s).glob("*.json")}
    assert not seen.intersection(_key(p) for s in held for p in (ROOT / s).glob("*.json"))


@pytest.mark.parametrize("name", V2)
def test_v2_sets_cover_every_family_and_size(name):
    specs = [load(p) for p in sorted((ROOT / name).glob("*.json"))]
    assert {s.family for s in specs} == set(MANIFEST.families)
    for part in SETS[name].parts:
        lo, hi = part.sizes
        inside = [s for s in specs if lo <= min(s.width, s.height) and max(s.width, s.height) <= hi]
        families = {s.family for s in inside}
        assert len(families) == min(part.count, len(MANIFEST.families)), (name, part.sizes)
        if part.agents:
            assert all(part.agents[0] <= s.max_agents <= part.agents[1] for s in inside)
    agents = [s.max_agents for s in specs]
    assert min(agents) == 20 and max(agents) == 240
    # Most scenarios are small: large ones cost far more per episode.
    sides = np.array([max(s.width, s.height) for s in specs])
    assert (sides <= 34).mean() >= 0.6 and (sides >= LARGE[0]).mean() <= 0.2


def test_test_set_has_large_crowded_maps():
    specs = [load(p) for p in (ROOT / "test").glob("*.json")]
    large = [s for s in specs if min(s.width, s.height) >= LARGE[0] and max(s.width, s.height) <= LARGE[1]
             and 160 <= s.max_agents <= 240]
    assert len(specs) >= 60 and len(large) >= 8


@pytest.mark.parametrize("name", V2)
def test_every_group_has_an_eligible_agent_under_the_baseline(name):
    # Steps only until every group has spawned: its first agent must be eligible (DESIGN §8),
    # SD measured from where it was actually born.
    for path in sorted((ROOT / name).glob("*.json")):
        spec = load(path)
        world = World.for_scenario(spec)
        first: dict[int, tuple[int, np.ndarray]] = {}
        seen = torch.zeros((1, spec.max_agents), dtype=torch.bool)

        def hook(positions, goal_ids, alive):
            nonlocal seen
            for e, slot in torch.nonzero(alive & ~seen).tolist():
                first.setdefault(int(episode.group[e, slot]), (episode.t, positions[e, slot].numpy().copy()))
            seen = alive.clone()

        episode = Episode(world, spec, BaselinePolicy(world), [0], on_step=hook)
        while len(first) < len(spec.groups) and not episode.finished:
            episode.step()
        assert len(first) == len(spec.groups), path.name
        groups = sorted(first)
        births = torch.tensor([first[g][0] for g in groups])
        sd = world.graph.distance(np.array([first[g][1] for g in groups]), np.array([spec.groups[g].goal for g in groups]))
        assert eligible(births, torch.as_tensor(sd), spec.horizon, spec.agent.v_max).all(), path.name
