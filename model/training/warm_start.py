"""The ES warm start that uses no expert (DESIGN §9): fit the RFU to pass ``v̄`` through unchanged.

After :func:`pass_through_fit` the learned rule answers ``v ≈ v̄`` everywhere, so ES iteration 0
behaves as the baseline ``π^b`` and the search starts from a rule that harms no one. (Starting
from IL weights instead is a separate, labelled variant: ``init="il"``.)
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from model.grnn import GRNN
from model.policy import follow_rule
from model.training.scenarios import Worlds
from sim.maps import Scenario


def pass_through_fit(net: GRNN, scenarios: Sequence[Scenario], steps: int, seed: int,
                     batch: int = 1024, lr: float = 1e-3, maps_per_batch: int = 4) -> float:
    """Fit the RFU to return ``v̄`` unchanged: ``min mean |π_θ − v̄|² / v_max²``, in place.

    States are drawn uniformly in the free blocks of the given maps, with the maps' own group
    goals; ``v̄ = SP(x, g)`` is the baseline's velocity. Returns the last minibatch's loss.
    """
    if steps == 0:
        return float("nan")
    gen = torch.Generator().manual_seed(seed)
    worlds = Worlds(scenarios)
    optimizer = torch.optim.Adam(net.parameters(), lr=lr)
    k = min(maps_per_batch, len(scenarios))
    loss = torch.tensor(float("nan"))
    net.train()
    for _ in range(steps):
        maps = torch.randperm(len(scenarios), generator=gen)[:k].tolist()
        errors = []
        for m in maps:
            world = worlds[m]
            centres = torch.tensor(world.grid.centres, dtype=torch.float64)  # the grid array is read-only
            n = batch // k
            block = torch.randint(len(centres), (n,), generator=gen)
            pos = centres[block] + torch.rand((n, 2), generator=gen, dtype=torch.float64) - 0.5
            goal = torch.randint(len(world.goals), (n,), generator=gen)
            with torch.no_grad():
                v_bar = world.graph.sp(pos, goal, world.v_max)
            hidden = net.hidden_states(world.grid)
            # A timed net passes v̄ through at every phase: steps drawn over one cycle.
            step = torch.randint(net.config.period, (n,), generator=gen) if net.config.timed else None
            v = follow_rule(net, hidden, world.grid, pos, v_bar, v_max=world.v_max, step=step)
            errors.append(((v - v_bar.to(hidden.dtype)) ** 2).sum(-1) / world.v_max ** 2)
        loss = torch.cat(errors).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    net.eval()
    return float(loss.detach())
