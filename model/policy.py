"""The learned policy ``π_θ`` behind the same interface as ``sim.rules`` (DESIGN §5, §6).

Bound to a :class:`~sim.world.World`, it runs the GRNN once for the world's block grid and then,
every step, answers ``policy(positions, goal_ids) -> velocities`` for all agents at once:

    v̄ = SP(x, g),   v = clamp(RFU(h^K_{I(x)}, x − I(x), v̄)),   v = clamp(v̄) off the block grid.
"""

from __future__ import annotations

import torch

from model.grnn import GRNN, batch_parameters
from sim.world import World, clamp_speed


class LearnedPolicy:
    """``π_θ`` for one world; optionally ``E`` parameter vectors for ``E`` environments (ES).

    The hidden states are a snapshot of the net's weights at construction: after changing the
    weights (a DAgger round, an ES update) call :meth:`refresh` or build a new policy.

    Args:
        world: the map, agent parameters and registered goals.
        net: the GRNN; its parameter dtype is the compute dtype (inputs are cast in, outputs
            back to float64 for the simulator).
        vectors: optional ``[E, D]`` parameter vectors; environment ``e`` of every call is then
            answered with vector ``e`` (its own hidden states and RFU), and calls must have
            shape ``[E, N, 2]``.
    """

    name = "learned"

    def __init__(self, world: World, net: GRNN, vectors: torch.Tensor | None = None):
        self.world = world
        self.net = net
        self.vectors = vectors
        self.refresh()

    def refresh(self) -> None:
        """Recompute the hidden states from the net's current weights (or ``vectors``)."""
        # Snapshot the weights too: hidden states from old weights with a live RFU would mix two nets.
        if self.vectors is None:
            self._weights = {name: p.detach().clone() for name, p in self.net.named_parameters()}
        else:
            self._weights = batch_parameters(self.net, self.vectors.detach().clone())
        self._dtype = self.net.param_dtype(self._weights)
        with torch.inference_mode():
            self.hidden = self.net.hidden_states(self.world.grid, self._weights)  # [(E,) B, hidden]

    def __call__(self, positions: torch.Tensor, goal_ids: torch.Tensor) -> torch.Tensor:
        """Rule-following velocities.

        Shapes:
            positions [..., 2] float64, goal_ids [...] -> [..., 2] float64
            with ``vectors`` [E, D]: positions [E, N, 2], goal_ids [E, N] -> [E, N, 2]
        """
        if self.vectors is not None and positions.shape[:1] != self.hidden.shape[:1]:
            raise ValueError(f"positions {tuple(positions.shape)} must lead with the {self.hidden.shape[0]} "
                             "environments of the parameter vectors")
        world = self.world
        with torch.inference_mode():
            v_bar = world.graph.sp(positions, goal_ids, world.v_max)
            block, offsets = world.grid.locate(positions)
            v = self.net.query(self.hidden, block, offsets.to(self._dtype), v_bar.to(self._dtype),
                               v_max=world.v_max, weights=self._weights)
        # Clamp again in float64: float32 rounding can leave |v| a few ulps above v_max.
        return clamp_speed(v.to(torch.float64), world.v_max)
