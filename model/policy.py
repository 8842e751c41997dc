"""The learned policy ``π_θ`` behind the same interface as ``sim.rules`` (DESIGN §5, §6).

Bound to a :class:`~sim.world.World`, it runs the GRNN once for the world's block grid and then,
every step, answers ``policy(positions, goal_ids) -> velocities`` for all agents at once:

    v̄ = SP(x, g),   v = clamp(RFU(h^K_{I(x)}, x − I(x), v̄)),   v = clamp(v̄) off the block grid.

The second half, the rule itself, is :meth:`LearnedPolicy.rule`: what the service answers for
agents that bring their own ``v̄``, and what its ``/rules`` draws. :func:`follow_rule` is the
same computation with gradients, for training. :func:`heading_responses` reads the rule as a
field: its answer to the four unit headings at every block centre (``/rules``, the exports).
"""

from __future__ import annotations

import torch

from model.grnn import GRNN, Weights, batch_parameters
from sim.blocks import BlockGrid
from sim.world import World, clamp_speed

HEADINGS = torch.tensor([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]], dtype=torch.float64)  # E, N, W, S


def follow_rule(net: GRNN, hidden: torch.Tensor, grid: BlockGrid, positions: torch.Tensor, v_bar: torch.Tensor, *,
                v_max: float, block: torch.Tensor | None = None, weights: Weights | None = None,
                step: float | torch.Tensor | None = None) -> torch.Tensor:
    """``clamp(RFU(h_{I(x)}, x − I(x), v̄[, φ(step)]))`` in the compute dtype (the hidden states' dtype), differentiable.

    Args:
        hidden: ``h^K`` of ``grid`` from :meth:`GRNN.hidden_states` (with ``weights``, if given).
        block: the block of each position where the caller already knows it; default ``I(x)``.
        step: the time in steps, which a timed net needs (one number or one per position).

    Shapes:
        hidden [B, hidden], positions [..., 2], v_bar [..., 2], block [...] -> [..., 2]
        batched weights: hidden [P, B, hidden], positions [P, N, 2] -> [P, N, 2]
    """
    dtype = hidden.dtype
    located, offsets = grid.locate(positions)
    block = located if block is None else block
    return net.query(hidden, block, offsets.to(dtype), v_bar.to(dtype), v_max=v_max, weights=weights, step=step)


class LearnedPolicy:
    """``π_θ`` for one world; optionally ``E`` parameter vectors for ``E`` environments (ES).

    The hidden states are a snapshot of the net's weights at construction: after changing the
    weights (a DAgger round, an ES update) call :meth:`refresh` or build a new policy.

    A timed net (``timed`` True) answers at a time: ``step`` is the step since the episode's
    (or the map's) start, which the simulator passes to every policy that is ``timed``.

    Args:
        world: the map, agent parameters and registered goals.
        net: the GRNN; its parameter dtype is the compute dtype (inputs are cast in, outputs
            back to float64 for the simulator).
        vectors: optional ``[E, D]`` parameter vectors; environment ``e`` of every call is then
            answered with vector ``e`` (its own hidden states and RFU), and calls must have
            shape ``[E, N, 2]``.
        hidden: hidden states already computed for this world's grid with the net's current
            weights (the service stores them per map); skips the GRNN pass. ``[B, hidden]``,
            or ``[E, B, hidden]`` with ``vectors``, in the net's dtype.
    """

    name = "learned"

    def __init__(self, world: World, net: GRNN, vectors: torch.Tensor | None = None, *,
                 hidden: torch.Tensor | None = None):
        self.world = world
        self.net = net
        self.vectors = vectors
        if hidden is None:
            self.refresh()
            return
        self._snapshot()
        lead = () if vectors is None else (len(vectors),)
        want = (*lead, world.grid.count, net.config.hidden)
        if tuple(hidden.shape) != want or hidden.dtype != self._dtype:
            raise ValueError(f"hidden states {tuple(hidden.shape)} {hidden.dtype} do not fit this world and net: "
                             f"need {want} {self._dtype}")
        self.hidden = hidden

    def _snapshot(self) -> None:
        # Snapshot the weights too: hidden states from old weights with a live RFU would mix two nets.
        if self.vectors is None:
            self._weights = {name: p.detach().clone() for name, p in self.net.named_parameters()}
        else:
            self._weights = batch_parameters(self.net, self.vectors.detach().clone())
        self._dtype = self.net.param_dtype(self._weights)

    def refresh(self) -> None:
        """Recompute the hidden states from the net's current weights (or ``vectors``)."""
        self._snapshot()
        with torch.inference_mode():
            self.hidden = self.net.hidden_states(self.world.grid, self._weights)  # [(E,) B, hidden]

    @property
    def timed(self) -> bool:
        """Whether the answers depend on the step (the net has a phase input)."""
        return self.net.config.timed

    def rule(self, positions: torch.Tensor, v_bar: torch.Tensor, block: torch.Tensor | None = None,
             step: float | torch.Tensor | None = None) -> torch.Tensor:
        """The rule's answer to tentative velocities: ``clamp(RFU(h_{I(x)}, x − I(x), v̄[, φ(step)]))``.

        Agents off the block grid get ``clamp(v̄)``.

        Args:
            positions: agent positions (float64).
            v_bar: their tentative velocities ``v̄``.
            block: the block of each position where the caller already knows it; default ``I(x)``.
            step: the time in steps; needed by a timed rule, ignored by a static one.

        Shapes:
            positions [..., 2], v_bar [..., 2], block [...] -> [..., 2] float64
            with ``vectors`` [E, D]: positions, v_bar [E, N, 2] -> [E, N, 2]
        """
        with torch.inference_mode():
            v = follow_rule(self.net, self.hidden, self.world.grid, positions, v_bar, v_max=self.world.v_max,
                            block=block, weights=self._weights, step=step)
        # Clamp again in float64: float32 rounding can leave |v| a few ulps above v_max.
        return clamp_speed(v.to(torch.float64), self.world.v_max)

    def __call__(self, positions: torch.Tensor, goal_ids: torch.Tensor,
                 step: float | torch.Tensor | None = None) -> torch.Tensor:
        """Rule-following velocities: :meth:`rule` of ``v̄ = SP(x, g)`` (at ``step`` for a timed rule).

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
        return self.rule(positions, v_bar, step=step)


def heading_responses(world: World, policy: LearnedPolicy | None,
                      step: float | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """The rule's velocity for ``v̄ = v_max · heading`` at every block centre, headings E, N, W, S.

    The one reading of a rule as a field: ``GET /maps/{id}/rules`` draws it and
    :mod:`model.export` classifies it. ``policy`` None is the baseline, ``v = clamp(v̄)``.
    A timed rule is read at ``step`` (its field at that time); a static one ignores it.

    Returns:
        (centres [B, 2], velocities [B, 4, 2]), float64.
    """
    centres = torch.tensor(world.grid.centres, dtype=torch.float64)  # the grid's arrays are read-only
    count = centres.shape[0]
    positions = centres[:, None, :].expand(count, 4, 2)
    v_bar = (world.v_max * HEADINGS).expand(count, 4, 2)
    if policy is None:
        return centres, clamp_speed(v_bar, world.v_max)
    block = torch.arange(count)[:, None].expand(count, 4)
    return centres, policy.rule(positions, v_bar, block, step=step)
