"""The traffic-rules command, run as a user runs it (in-process through main())."""

import json
from pathlib import Path

import numpy as np
import pytest

from server.cli import main

ROOT = Path(__file__).resolve().parents[2]
CROSS = {
    "version": 1, "name": "cross", "width": 6, "height": 6,
    "obstacles": [[0, 0, 2, 2], [4, 0, 6, 2], [0, 4, 2, 6], [4, 4, 6, 6]],
    "groups": [{"start": [0.5, 2.5], "goal": [5.5, 3.5]}, {"start": [5.5, 2.5], "goal": [0.5, 3.5]}],
    "max_agents": 4, "horizon": 120,
}


def _write(tmp_path, name, data):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def test_validate_good_and_bad(tmp_path, capsys):
    good = _write(tmp_path, "good.json", CROSS)
    bad = _write(tmp_path, "bad.json", dict(CROSS, obstacles=[[0, 0, 2, 2], [4.5, 2, 6, 4]]))
    assert main(["validate", str(good)]) == 0
    assert "ok    " in capsys.readouterr().out
    assert main(["validate", str(good), str(bad)]) == 2
    out = capsys.readouterr().out
    assert f"error {bad}: obstacles[1]: corner (4.5, 2) is not on the block grid" in out
    assert main(["validate", "--json", str(tmp_path)]) == 2
    report = json.loads(capsys.readouterr().out)
    assert report["valid"] == 1 and report["invalid"] == 1


def test_validate_shipped_sets_summary(capsys):
    dirs = [str(ROOT / "scenarios" / s) for s in ("il_train_v1", "rl_train_v1", "test_v1")]
    assert main(["validate", "--summary", *dirs]) == 0
    assert "235 files: 235 valid, 0 invalid" in capsys.readouterr().out


def test_info_json(tmp_path, capsys):
    assert main(["info", "--json", str(_write(tmp_path, "c.json", CROSS))]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["free_blocks"] == 20 and info["road_map"]
    assert info["cells"] == {"horizontal": 0, "vertical": 0, "junction": 5}
    assert info["graph_vertices"] == 4  # the four inner building corners, inflated


def test_path_json_matches_the_library(tmp_path, capsys):
    from sim.paths import VisibilityGraph

    queries = [[[0.5, 2.5], [5.5, 3.5]], [[2.5, 0.5], [3.5, 5.5]], [[0.5, 2.5], [1.0, 1.0]]]
    q = _write(tmp_path, "q.json", queries)
    m = _write(tmp_path, "c.json", CROSS)
    assert main(["path", str(m), "--queries", str(q), "--json", "--radius", "0"]) == 0
    out = json.loads(capsys.readouterr().out)
    graph = VisibilityGraph.build(6, 6, np.array(CROSS["obstacles"], dtype=float), 0.0)
    expected = graph.distance(np.array(queries)[:2, 0], np.array(queries)[:2, 1])
    assert np.allclose(out["distances"][:2], expected)
    assert out["distances"][2] is None  # inside a building: unreachable
    assert out["distances"][1] == pytest.approx(26**0.5)  # straight up the vertical road


def test_path_rejects_malformed_queries(tmp_path, capsys):
    m = _write(tmp_path, "c.json", CROSS)
    q = _write(tmp_path, "q.json", [[1, 2, 3]])
    assert main(["path", str(m), "--queries", str(q)]) == 2
    assert "expected [[[sx, sy], [gx, gy]], ...]" in capsys.readouterr().err


def test_generate_is_deterministic_and_protects_files(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["generate", "--seed", "5", "--count", "3", "--out", str(a)]) == 0
    assert main(["generate", "--seed", "5", "--count", "3", "--out", str(b), "--prefix", "a"]) == 0
    assert [p.read_text() for p in sorted(a.glob("*.json"))] == [p.read_text() for p in sorted(b.glob("*.json"))]
    first = sorted(a.glob("*.json"))[0]
    first.write_text(first.read_text().replace('"horizon": 500', '"horizon": 400'))
    assert main(["generate", "--seed", "5", "--count", "3", "--out", str(a)]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert '"horizon": 400' in first.read_text()  # the user's edit survives
    assert main(["generate", "--seed", "5", "--count", "3", "--out", str(a), "--force"]) == 0


def test_generate_v1_by_default_writes_the_shipped_v1_files(tmp_path, capsys):
    out = tmp_path / "test_v1"
    assert main(["generate", "--seed", "3", "--count", "4", "--out", str(out), "--prefix", "test"]) == 0
    assert "family roads_v1, seed 3" in capsys.readouterr().out
    for path in sorted(out.glob("*.json")):
        assert path.read_bytes() == (ROOT / "scenarios" / "test_v1" / path.name).read_bytes()


def test_generate_a_v2_family_with_its_ranges(tmp_path, capsys):
    out = tmp_path / "rings"
    assert main(["generate", "--family", "rings", "--seed", "4", "--count", "2", "--out", str(out),
                 "--min-size", "40", "--max-size", "44", "--densities", "0.2", "0.3", "--agents", "20", "100"]) == 0
    files = sorted(out.glob("*.json"))
    assert [p.name for p in files] == ["rings-000-rings.json", "rings-001-rings.json"]
    for path in files:
        data = json.loads(path.read_text())
        assert data["family"] == "rings" and 40 <= data["width"] <= 44 and 20 <= data["max_agents"] <= 100
    with pytest.raises(SystemExit):
        main(["generate", "--family", "castles", "--seed", "1", "--count", "1", "--out", str(out)])
    assert "unknown family 'castles'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["generate", "--seed", "1", "--out", str(out)])
    assert "needs --count" in capsys.readouterr().err


def test_generate_from_a_manifest_regenerates_and_prunes(tmp_path, capsys):
    manifest = tmp_path / "sets.json"
    manifest.write_text(json.dumps({"families": ["roads", "corridors"], "sets": [
        {"name": "a", "seed": 1, "parts": [{"count": 3, "sizes": [12, 16]}]},
        {"name": "b", "seed": 2, "apart_from": ["a"], "parts": [{"count": 2, "sizes": [12, 14]}]},
        {"name": "a_v1", "seed": 3, "prefix": "test", "parts": [{"family": "roads_v1", "count": 2}]}]}))
    assert main(["generate", "--manifest", str(manifest)]) == 0
    out = capsys.readouterr().out
    assert "wrote 3 scenarios to" in out and "roads 2, corridors 1" in out
    assert sorted(p.name for p in (tmp_path / "a").glob("*.json")) == [
        "a-000-corridors.json", "a-000-roads.json", "a-001-roads.json"]
    assert (tmp_path / "a_v1" / "test-001.json").read_bytes() == (ROOT / "scenarios/test_v1/test-001.json").read_bytes()
    (tmp_path / "b" / "stale.json").write_text("{}")
    assert main(["generate", "--manifest", str(manifest), "--only", "b"]) == 2  # builds a for apart_from, writes b only
    assert "stale.json: exists with other content" in capsys.readouterr().err
    assert main(["generate", "--manifest", str(manifest), "--only", "b", "--force"]) == 0
    assert not (tmp_path / "b" / "stale.json").exists()
    assert main(["generate", "--manifest", str(manifest), "--only", "c"]) == 2
    assert "no set 'c'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["generate", "--manifest", str(manifest), "--seed", "1"])
    assert "--manifest takes its sets from the file" in capsys.readouterr().err


def test_simulate_json_and_trajectory(tmp_path, capsys):
    s = _write(tmp_path, "c.json", CROSS)
    traj = tmp_path / "t.npz"
    assert main(["simulate", str(s), "--policy", "expert", "--runs", "2", "--json", "--trajectory", str(traj)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["seed"] for r in out["runs"]] == [0, 1]
    assert all(r["collisions"] == 0 for r in out["runs"])
    data = np.load(traj)
    assert data["positions"].shape == (121, 2, 4, 2)


def test_simulate_refuses_unknown_policy_and_plain_maps(tmp_path, capsys):
    s = _write(tmp_path, "c.json", CROSS)
    with pytest.raises(SystemExit) as info:
        main(["simulate", str(s), "--policy", "magic"])
    assert info.value.code == 2
    plain = _write(tmp_path, "m.json", {k: v for k, v in CROSS.items() if k in ("version", "name", "width", "height", "obstacles")})
    with pytest.raises(SystemExit):
        main(["simulate", str(plain)])
    assert "cannot be simulated" in capsys.readouterr().err


def test_evaluate_writes_the_json_shape(tmp_path, capsys):
    d = tmp_path / "set"
    d.mkdir()
    _write(d, "a.json", CROSS)
    _write(d, "b.json", dict(CROSS, name="b"))
    out = tmp_path / "r.json"
    assert main(["evaluate", "--scenarios", str(d), "--policies", "baseline,rules=expert", "--runs", "2",
                 "--json", str(out), "--quiet"]) == 0
    table = capsys.readouterr().out
    assert "| baseline |" in table and "| rules |" in table
    results = json.loads(out.read_text())
    assert set(results["policies"]) == {"baseline", "rules"}
    for s in results["policies"].values():
        assert {"mean", "std"} <= set(s["R0"]) and {"mean", "std"} <= set(s["Rinf"])
        assert {"delivered", "stuck", "collisions"} <= set(s)
    assert results["scenarios"] == ["cross", "b"] and results["runs"] == 2


def test_evaluate_by_family_reports_unscored_episodes(tmp_path, capsys):
    d = tmp_path / "set"
    d.mkdir()
    _write(d, "a.json", dict(CROSS, family="roads"))
    _write(d, "b.json", dict(CROSS, name="short", family="roads", horizon=20))  # no agent can be eligible
    _write(d, "c.json", dict(CROSS, name="plain"))
    out = tmp_path / "r.json"
    assert main(["evaluate", "--scenarios", str(d), "--policies", "baseline", "--runs", "2", "--by", "family",
                 "--json", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "family roads (2 scenarios):" in printed and "family unlabelled (1 scenario):" in printed
    assert "all families (3 scenarios):" in printed
    assert "| delivered / 1k steps | stuck share |" in printed and "| 4 of 6 |" in printed
    assert "unscored (no eligible agent), left out of R_0 / R_∞: baseline 2 of 6 episodes (short ×2)" in printed
    results = json.loads(out.read_text())
    s = results["policies"]["baseline"]
    assert (s["episodes"], s["episodes_scored"], s["episodes_unscored"], s["episodes_nonfinite"]) == (6, 4, 2, 0)
    assert s["unscored"] == {"short": 2}
    assert {"mean", "std", "n"} <= set(s["delivered_per_1k"]) and {"mean", "std", "n"} <= set(s["stuck_share"])
    assert set(results["families"]) == {"roads", "unlabelled"}
    assert results["families"]["roads"]["baseline"]["unscored"] == {"short": 2}
    assert len(results["per_scenario"]["baseline"]["short"]) == 2


def test_evaluate_refuses_two_scenarios_with_one_name(tmp_path, capsys):
    d = tmp_path / "set"
    d.mkdir()
    _write(d, "a.json", CROSS)
    _write(d, "b.json", CROSS)
    assert main(["evaluate", "--scenarios", str(d), "--runs", "1", "--quiet"]) == 2
    assert "scenario names must be unique, repeated: cross" in capsys.readouterr().err


def test_simulate_with_a_model_directory(tmp_path, capsys):
    import torch

    from model.grnn import GRNN, GRNNConfig
    from model.weights import ModelMeta, save

    torch.manual_seed(0)
    model_dir = save(tmp_path / "m", GRNN(GRNNConfig(k=2)), ModelMeta(radius=0.3, v_max=0.2, method="test"))
    s = _write(tmp_path, "c.json", CROSS)
    assert main(["simulate", str(s), "--policy", f"mine={model_dir}", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["policy"] == "mine" and out["runs"][0]["collisions"] == 0
    (model_dir / "model.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(SystemExit) as info:
        main(["simulate", str(s), "--policy", str(model_dir)])
    assert info.value.code == 2
    assert "model.safetensors" in capsys.readouterr().err
