"""The ES warm start (model.training.warm_start): the RFU fitted to pass v̄ through."""

import torch

from model.grnn import GRNN, GRNNConfig
from model.policy import LearnedPolicy
from model.training.warm_start import pass_through_fit
from sim.rules import BaselinePolicy


def _net(seed=0):
    torch.manual_seed(seed)
    return GRNN(GRNNConfig(k=2))


def test_pass_through_fit_makes_the_rule_the_baseline(plus_spec, plus_world):
    net = _net()
    pos = torch.tensor([[[0.7, 2.4], [3.4, 1.2], [4.6, 3.3]]], dtype=torch.float64)
    gid = torch.tensor([[0, 2, 1]])
    base = BaselinePolicy(plus_world)(pos, gid)
    before = (LearnedPolicy(plus_world, net)(pos, gid) - base).norm().item()
    loss = pass_through_fit(net, [plus_spec], steps=150, seed=0, batch=256, lr=3e-3)
    after = (LearnedPolicy(plus_world, net)(pos, gid) - base).norm().item()
    assert loss < 0.02 and after < 0.25 * before, (loss, before, after)
