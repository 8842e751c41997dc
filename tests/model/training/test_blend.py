"""A rule between two rules (model.training.blend, ``traffic-rules blend``)."""

import pytest
import torch

from model.grnn import GRNN, GRNNConfig, parameter_vector, with_period
from model.training.blend import blend
from model.weights import ModelMeta, WeightsError, load, save
from server.cli import main

META = ModelMeta(radius=0.3, v_max=0.2, method="rl-es", dataset="scenarios/rl_train")


@pytest.fixture
def pair(tmp_path):
    torch.manual_seed(0)
    static = GRNN(GRNNConfig(k=2))
    torch.manual_seed(1)
    timed = GRNN(GRNNConfig(k=2, period=60))
    save(tmp_path / "static", static, META)
    save(tmp_path / "timed", timed, META)
    return tmp_path / "static", tmp_path / "timed"


def test_the_ends_are_the_two_rules_and_the_middle_is_their_mean(pair):
    static_dir, timed_dir = pair
    static, timed = load(static_dir)[0], load(timed_dir)[0]
    start, meta = blend(static_dir, timed_dir, 0.0)
    assert start.config == timed.config  # the static rule, with zero phase weights
    assert torch.equal(parameter_vector(start), parameter_vector(with_period(static, 60)))
    assert torch.equal(parameter_vector(blend(static_dir, timed_dir, 1)[0]), parameter_vector(timed))
    middle = parameter_vector(blend(static_dir, timed_dir, 0.5)[0])
    expected = 0.5 * (parameter_vector(with_period(static, 60)).double() + parameter_vector(timed).double())
    assert torch.allclose(middle.double(), expected, atol=1e-7) and middle.dtype == torch.float32
    assert meta.method == "rl-es" and meta.config["blend"]["weight"] == 0.0
    assert meta.config["blend"]["from"] == str(static_dir)


def test_a_blend_with_an_expert_taught_rule_is_labelled_and_bad_pairs_are_refused(tmp_path, pair):
    static_dir, timed_dir = pair
    save(tmp_path / "il", load(static_dir)[0], ModelMeta(radius=0.3, v_max=0.2, method="il"))
    assert blend(tmp_path / "il", timed_dir, 0.5)[1].method == "rl-es-from-il"
    for weight in (-0.1, 1.5, float("nan"), True):
        with pytest.raises(ValueError, match="weight must be a number in"):
            blend(static_dir, timed_dir, weight)
    save(tmp_path / "k3", GRNN(GRNNConfig(k=3)), META)
    with pytest.raises(ValueError, match="different architectures"):
        blend(tmp_path / "k3", timed_dir, 0.5)
    with pytest.raises(ValueError, match="different architectures"):  # timed into static: no
        blend(timed_dir, static_dir, 0.5)
    save(tmp_path / "big", load(static_dir)[0], ModelMeta(radius=0.5, v_max=0.2, method="rl-es"))
    with pytest.raises(ValueError, match="other agents"):
        blend(tmp_path / "big", timed_dir, 0.5)
    with pytest.raises(WeightsError):
        blend(tmp_path / "nowhere", timed_dir, 0.5)


def test_the_command_writes_the_blend_and_never_overwrites_a_model(tmp_path, pair, capsys):
    static_dir, timed_dir = pair
    out = tmp_path / "out"
    assert main(["blend", str(static_dir), str(timed_dir), "--weight", "0.25", "--out", str(out)]) == 0
    written = out.joinpath("model.safetensors").read_bytes()
    assert torch.equal(parameter_vector(load(out)[0]), parameter_vector(blend(static_dir, timed_dir, 0.25)[0]))
    assert main(["blend", str(static_dir), str(timed_dir), "--weight", "0.5", "--out", str(out)]) == 2
    assert "holds a model already" in capsys.readouterr().err
    assert out.joinpath("model.safetensors").read_bytes() == written
    assert main(["blend", str(static_dir), str(timed_dir), "--weight", "2", "--out", str(tmp_path / "o2")]) == 2
    assert "weight must be a number in [0, 1], got 2.0" in capsys.readouterr().err
    assert not (tmp_path / "o2").exists()
