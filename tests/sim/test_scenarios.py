"""Every shipped scenario file: discovered, validated, regenerable, and sets kept apart."""

from pathlib import Path

import pytest

from sim.generator import generate_set
from sim.maps import Scenario, dumps, load, parse_scenario

ROOT = Path(__file__).resolve().parents[2] / "scenarios"
SETS = {"il_train": (1, 120), "rl_train": (2, 85), "test": (3, 30)}  # seed, count (scenarios/README.md)
FILES = sorted(ROOT.glob("*/*.json"))


def test_sets_have_their_sizes():
    for name, (_, count) in SETS.items():
        assert len(list((ROOT / name).glob("*.json"))) == count, name


@pytest.mark.parametrize("path", FILES, ids=[f"{p.parent.name}/{p.stem}" for p in FILES])
def test_every_shipped_scenario_validates(path):
    spec = load(path)
    assert isinstance(spec, Scenario)
    assert spec.name == path.stem
    assert dumps(spec).encode("utf-8") == path.read_bytes()  # canonical form, so regeneration compares bytes


@pytest.mark.parametrize("name", SETS)
def test_sets_regenerate_exactly(name):
    seed, count = SETS[name]
    for data in generate_set(seed, count, name.replace("_", "-")):
        spec = parse_scenario(data)
        assert (ROOT / name / f"{spec.name}.json").read_bytes() == dumps(spec).encode("utf-8")  # as save writes it


def test_test_maps_never_seen_in_training():
    def key(path):
        spec = load(path)
        return spec.width, spec.height, tuple(sorted(spec.obstacles))

    train = {key(p) for s in ("il_train", "rl_train") for p in (ROOT / s).glob("*.json")}
    test = [key(p) for p in (ROOT / "test").glob("*.json")]
    assert not train.intersection(test)
