"""train-rl's flags reach the ES request (server.cli.train); nothing is trained."""

from model.training import EvolutionRequest
from server.cli import build_parser
from server.cli.train import _request


def test_train_rl_flags_become_the_request():
    args = build_parser().parse_args(["train-rl", "--out", "o", "--scenarios-per-iteration", "3", "--iterations", "9"])
    request = _request(EvolutionRequest, args)
    assert request.scenarios_per_iteration == 3 and request.iterations == 9
    assert _request(EvolutionRequest, build_parser().parse_args(["train-rl", "--out", "o"])).scenarios_per_iteration is None
    assert EvolutionRequest(out="o").validation_count == 14


def test_guard_flags_become_the_request():
    args = build_parser().parse_args(["train-rl", "--out", "o", "--guard", "models/rl", "--guard-weight", "2"])
    request = _request(EvolutionRequest, args)
    assert (request.guard, request.guard_weight) == ("models/rl", 2.0)
