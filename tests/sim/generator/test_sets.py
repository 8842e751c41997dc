"""Sets, the manifest and writing a set (sim/generator/sets.py)."""

import json

import pytest

from sim.generator import FAMILIES, Part, SetClash, SetSpec, build_set, generate, generate_set, load_manifest, write_set
from sim.generator.sets import deal
from sim.maps import dumps, parse_scenario


def _manifest(tmp_path, **changes):
    data = {"version": 1, "families": ["roads", "rings"],
            "sets": [{"name": "a", "seed": 1, "parts": [{"count": 3, "sizes": [12, 16]}]}]}
    data.update(changes)
    path = tmp_path / "sets.json"
    path.write_text(json.dumps(data))
    return path


def test_parts_without_a_family_are_dealt_round_robin():
    part = Part(count=7)
    assert deal(part, ["a", "b", "c"]) == [("a", 3), ("b", 2), ("c", 2)]
    assert deal(part, ["a", "b", "c"], turn=1) == [("a", 2), ("b", 3), ("c", 2)]
    assert deal(Part(count=2), ["a", "b", "c"]) == [("a", 1), ("b", 1)]
    assert deal(Part(count=5, family="rings"), ["a", "b"]) == [("rings", 5)]


def test_a_family_index_runs_on_across_parts():
    spec = SetSpec(name="x", seed=3, parts=(Part(count=2, sizes=(12, 14)), Part(count=2, sizes=(20, 20))))
    out = build_set(spec, ["roads", "rings"])
    assert [s["name"] for s in out] == ["x-000-roads", "x-000-rings", "x-001-roads", "x-001-rings"]
    assert out[1::2] == generate("rings", 3, 1, "x", sizes=(12, 14)) + generate("rings", 3, 1, "x", sizes=(20, 20), start=1)
    assert all(s["width"] == 20 for s in out[2:])


def test_v1_parts_are_v1_scenarios_with_their_family():
    spec = SetSpec(name="t_v1", seed=3, prefix="test", parts=(Part(count=2, family="roads_v1"),))
    out = build_set(spec, list(FAMILIES))
    assert [{k: v for k, v in s.items() if k != "family"} for s in out] == generate_set(3, 2, "test")
    assert {s["family"] for s in out} == {"roads_v1"}
    with pytest.raises(ValueError, match="fixed crowd"):
        generate("roads_v1", 3, 1, "t", densities=(0.1, 0.2))


def test_manifest_loads_and_refuses_what_it_does_not_know(tmp_path):
    manifest = load_manifest(_manifest(tmp_path))
    assert manifest.families == ("roads", "rings") and manifest.named("a").label == "a"
    with pytest.raises(KeyError, match="no set 'b'"):
        manifest.named("b")
    with pytest.raises(ValueError, match="unknown family 'castles'"):
        load_manifest(_manifest(tmp_path, families=["roads", "castles"]))
    with pytest.raises(ValueError, match="colour"):
        load_manifest(_manifest(tmp_path, sets=[{"name": "a", "seed": 1, "colour": "red", "parts": [{"count": 1}]}]))
    with pytest.raises(ValueError, match="appears twice"):
        load_manifest(_manifest(tmp_path, sets=[{"name": "a", "seed": 1, "parts": [{"count": 1}]}] * 2))
    with pytest.raises(ValueError, match="fixed crowd"):
        load_manifest(_manifest(tmp_path, sets=[{"name": "a", "seed": 1, "parts": [
            {"count": 1, "family": "roads_v1", "agents": [20, 30]}]}]))


def test_write_set_protects_files_and_prunes_stale_ones(tmp_path):
    scenarios = generate("roads", 1, 2, "w", sizes=(12, 12))
    assert write_set(tmp_path, scenarios) == 2
    first = tmp_path / "w-000-roads.json"
    assert first.read_text() == dumps(parse_scenario(scenarios[0]))
    first.write_text(first.read_text().replace('"horizon": 500', '"horizon": 400'))
    (tmp_path / "old.json").write_text("{}")
    with pytest.raises(SetClash, match="pass --force"):
        write_set(tmp_path, scenarios)
    assert '"horizon": 400' in first.read_text()  # the user's edit survives
    write_set(tmp_path, scenarios, force=True)
    assert (tmp_path / "old.json").exists()  # not pruning: other files are not ours
    with pytest.raises(SetClash) as err:
        write_set(tmp_path, scenarios, prune=True)
    assert err.value.paths == [tmp_path / "old.json"]
    write_set(tmp_path, scenarios, prune=True, force=True)
    assert sorted(p.name for p in tmp_path.glob("*.json")) == ["w-000-roads.json", "w-001-roads.json"]
