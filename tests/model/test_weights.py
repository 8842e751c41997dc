"""Weights: safetensors + JSON sidecar round trip, refusals with clear errors, the git hash."""

import hashlib
import json
import pickle
import subprocess
from pathlib import Path

import pytest
import torch
from safetensors.torch import save as st_save

from model.grnn import GRNNConfig
from model.weights import FORMAT_VERSION, ModelMeta, WeightsError, git_hash, load, save

META = ModelMeta(radius=0.3, v_max=0.2, dataset="scenarios/il_train", method="IL", iterations=1000, rounds=3,
                 metrics={"R0": 0.8, "Rinf": float("nan")}, config={"lr": 1e-4})


@pytest.fixture
def saved(tmp_path, make_net):
    net = make_net("sum", k=4)
    return save(tmp_path / "m", net, META), net


def _edit_sidecar(directory: Path, change) -> None:
    path = directory / "model.json"
    side = json.loads(path.read_text())
    change(side)
    path.write_text(json.dumps(side))


def _refused(directory: Path, file: str, reason: str) -> None:
    with pytest.raises(WeightsError, match=reason) as err:
        load(directory)
    assert err.value.path.name == file and file in str(err.value)


def test_round_trip_gives_identical_outputs(saved, plus_world):
    directory, net = saved
    loaded, meta = load(directory)
    assert loaded.config == GRNNConfig(k=4, aggregate="sum") and not loaded.training
    x = torch.rand(50, 2) * 6
    block = plus_world.grid.locate(x.double())[0]
    v_bar = torch.rand(50, 2) * 0.2
    with torch.no_grad():
        a = net.query(net.hidden_states(plus_world.grid), block, x % 1 - 0.5, v_bar, v_max=0.2)
        b = loaded.query(loaded.hidden_states(plus_world.grid), block, x % 1 - 0.5, v_bar, v_max=0.2)
    assert torch.equal(a, b)
    assert (meta.radius, meta.v_max, meta.dataset, meta.method, meta.iterations, meta.rounds) == \
        (0.3, 0.2, "scenarios/il_train", "IL", 1000, 3)
    assert meta.metrics == {"R0": 0.8, "Rinf": None}  # JSON has no NaN
    assert meta.config == {"lr": 1e-4} and meta.date


def test_float64_nets_round_trip(tmp_path, make_net):
    net = make_net(dtype=torch.float64)
    loaded, _ = load(save(tmp_path, net, META))
    assert loaded.param_dtype() == torch.float64
    assert all(torch.equal(p, q) for p, q in zip(net.parameters(), loaded.parameters()))


def test_sidecar_records_the_git_hash(saved):
    directory, _ = saved
    side = json.loads((directory / "model.json").read_text())
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not in a git checkout")
    assert len(head) == 40 and side["git_hash"] == head
    assert side["format_version"] == FORMAT_VERSION
    assert side["architecture"] == {"k": 4, "aggregate": "sum", "hidden": 32}
    assert side["agent"] == {"radius": 0.3, "v_max": 0.2}


def test_git_hash_is_unknown_outside_a_repository(tmp_path):
    assert git_hash(tmp_path) == "unknown"


def test_save_leaves_no_temporary_files_and_replaces_in_place(saved, make_net):
    directory, _ = saved
    save(directory, make_net(seed=5), META)
    assert sorted(p.name for p in directory.iterdir()) == ["model.json", "model.safetensors"]
    assert load(directory)[0].config.aggregate == "concat"


@pytest.mark.parametrize("file", ["model.json", "model.safetensors"])
def test_missing_files_are_refused(saved, file):
    directory, _ = saved
    (directory / file).unlink()
    _refused(directory, file, "missing")


def test_a_missing_directory_is_refused(tmp_path):
    _refused(tmp_path / "nothing", "model.json", "missing")


def test_corrupted_weights_are_refused_by_checksum(saved):
    directory, _ = saved
    path = directory / "model.safetensors"
    data = bytearray(path.read_bytes())
    data[-3] ^= 0xFF  # one flipped bit in the tensor data still parses as safetensors
    path.write_bytes(bytes(data))
    _refused(directory, "model.safetensors", "checksum")


@pytest.mark.parametrize("blob", [b"not a safetensors file", b"\xff" * 8 + b"{}", pickle.dumps({"a": 1})])
def test_unparseable_weights_are_refused_even_with_a_matching_checksum(saved, blob):
    directory, _ = saved
    (directory / "model.safetensors").write_bytes(blob)
    _edit_sidecar(directory, lambda s: s.update(weights_sha256=hashlib.sha256(blob).hexdigest()))
    _refused(directory, "model.safetensors", "not a readable safetensors file")


def test_a_pickled_checkpoint_is_never_unpickled(saved):
    directory, net = saved
    path = directory / "model.safetensors"
    torch.save(net.state_dict(), path)
    _refused(directory, "model.safetensors", "checksum")
    _edit_sidecar(directory, lambda s: s.update(weights_sha256=hashlib.sha256(path.read_bytes()).hexdigest()))
    _refused(directory, "model.safetensors", "not a readable safetensors file")


def test_shapes_that_do_not_match_the_sidecar_are_refused(saved):
    directory, _ = saved
    _edit_sidecar(directory, lambda s: s["architecture"].update(aggregate="concat"))  # H expects 160 inputs
    _refused(directory, "model.safetensors", r"update_net\.layers\.0\.weight.*shape \(32, 64\).*needs \(32, 160\)")


def test_tensor_names_that_do_not_match_are_refused(saved):
    directory, net = saved
    state = {k: v for k, v in net.state_dict().items() if not k.startswith("rfu.")}
    state["extra"] = torch.zeros(3)
    blob = st_save(state)
    (directory / "model.safetensors").write_bytes(blob)
    _edit_sidecar(directory, lambda s: s.update(weights_sha256=hashlib.sha256(blob).hexdigest()))
    _refused(directory, "model.safetensors", r"missing \['rfu\.layers\.0\.bias'.*unexpected \['extra'\]")


@pytest.mark.parametrize("change, reason", [
    (lambda s: s["architecture"].update(heads=4), r"unknown architecture keys \['heads'\]"),
    (lambda s: s["architecture"].pop("k"), r"architecture lacks \['k'\]"),
    (lambda s: s["architecture"].update(aggregate="max"), "aggregate must be"),
    (lambda s: s.update(format_version=2), "unsupported format_version 2"),
    (lambda s: s.pop("format_version"), "unsupported format_version None"),
    (lambda s: s.update(surprise=1), r"unknown keys \['surprise'\]"),
    (lambda s: s.update(dtype="int8"), "dtype must be"),
    (lambda s: s["training"].update(epochs=3), r"unknown training keys \['epochs'\]"),
    (lambda s: s["agent"].update(v_max="fast"), "agent.v_max must be a positive number"),
])
def test_malformed_sidecars_are_refused(saved, change, reason):
    directory, _ = saved
    _edit_sidecar(directory, change)
    _refused(directory, "model.json", reason)


def test_sidecar_that_is_not_json_is_refused(saved):
    directory, _ = saved
    (directory / "model.json").write_text("{not json")
    _refused(directory, "model.json", "not valid JSON")
