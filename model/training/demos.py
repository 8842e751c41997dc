"""What a DAgger run collects: labelled demonstrations, and the mixture policy that visits them.

:func:`collect` rolls a policy out with :func:`sim.episode.rollout` (the rollout IL and ES share)
and a :class:`StateRecorder` on its ``on_step`` hook labels the visited states with the expert
(DESIGN §9); :class:`DemoSet` aggregates them; :class:`MixturePolicy` is DAgger's
``β π* + (1 − β) π̂``.

A sample is what the RFU sees plus the expert's answer,
``(map id, block id, x − I(x), v̄, π*(x, g))``: 32 bytes (two int32 and three float32 pairs).
Per map only its geometry is kept (width, height, obstacles), from which the block network that
the GRNN runs over is rebuilt; the hidden states themselves depend on the weights and are
recomputed, with gradients, for each minibatch.

DAgger aggregates every round's samples. To keep memory bounded the set is a reservoir
(Vitter's algorithm R): once ``capacity`` samples are held, the ``n``-th sample offered replaces
a random slot with probability ``capacity / n``, so the set stays a uniform sample of everything
ever collected, old rounds included.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from model.training.scenarios import with_horizon
from sim.blocks import BlockGrid
from sim.episode import EpisodeConfig, EpisodeResult, rollout
from sim.maps import Scenario
from sim.rules import ExpertPolicy
from sim.world import World

SAMPLE_BYTES = 4 + 4 + 3 * 2 * 4  # map id, block id (int32); offset, v̄, target (float32 × 2)
_FIELDS = ("map_id", "block", "offset", "v_bar", "target")


@dataclass(frozen=True)
class Samples:
    """Labelled states of one map, as collected from a rollout.

    Shapes:
        block [S] int64; offset, v_bar, target [S, 2] float32
    """

    block: torch.Tensor
    offset: torch.Tensor
    v_bar: torch.Tensor
    target: torch.Tensor

    def __len__(self) -> int:
        return len(self.block)

    @staticmethod
    def cat(parts: list[Samples]) -> Samples:
        if not parts:
            empty = torch.zeros((0, 2), dtype=torch.float32)
            return Samples(torch.zeros(0, dtype=torch.long), empty, empty, empty)
        return Samples(*(torch.cat([getattr(p, f) for p in parts]) for f in _FIELDS[1:]))


class DemoSet:
    """The aggregated DAgger data set: a bounded reservoir of samples over many maps.

    Args:
        capacity: the most samples held at once.

    Attributes:
        seen: samples ever offered (the reservoir's ``n``).
        names: map names, indexed by map id.
        grids: the block network of each map, indexed by map id.
    """

    def __init__(self, capacity: int):
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity}")
        self.capacity = capacity
        self.seen = 0
        self.names: list[str] = []
        self.grids: list[BlockGrid] = []
        self._geometry: list[dict] = []
        self.map_id = torch.zeros(0, dtype=torch.int32)
        self.block = torch.zeros(0, dtype=torch.int32)
        self.offset = torch.zeros((0, 2), dtype=torch.float32)
        self.v_bar = torch.zeros((0, 2), dtype=torch.float32)
        self.target = torch.zeros((0, 2), dtype=torch.float32)
        self._groups: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None

    def __len__(self) -> int:
        return len(self.map_id)

    @property
    def nbytes(self) -> int:
        return len(self) * SAMPLE_BYTES

    def map_index(self, spec) -> int:
        """The id of a map (anything with ``name``, ``width``, ``height``, ``obstacle_array()``), registered once."""
        if spec.name in self.names:
            return self.names.index(spec.name)
        self._add_map(spec.name, spec.width, spec.height, spec.obstacle_array().tolist())
        return len(self.names) - 1

    def _add_map(self, name: str, width: int, height: int, obstacles: list) -> None:
        self.names.append(name)
        self._geometry.append({"name": name, "width": width, "height": height, "obstacles": obstacles})
        rects = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4)
        self.grids.append(BlockGrid.build(width, height, rects))

    def add(self, map_id: int, samples: Samples, generator: torch.Generator) -> None:
        """Offer ``samples`` of map ``map_id`` to the reservoir.

        Args:
            generator: draws the replaced slots (its state is part of a checkpoint).
        """
        k = len(samples)
        if k == 0:
            return
        new = {"map_id": torch.full((k,), map_id, dtype=torch.int32), "block": samples.block.to(torch.int32),
               "offset": samples.offset.float(), "v_bar": samples.v_bar.float(), "target": samples.target.float()}
        room = min(k, self.capacity - len(self))
        if room:
            for f in _FIELDS:
                setattr(self, f, torch.cat([getattr(self, f), new[f][:room]]))
        rest = k - room
        if rest:
            # Algorithm R: the i-th sample offered (0-based) takes slot j ~ U{0..i} if j < capacity.
            index = torch.arange(self.seen + room, self.seen + k, dtype=torch.float64)
            slot = (torch.rand(rest, generator=generator, dtype=torch.float64) * (index + 1)).long()
            source = torch.arange(room, k)
            hit = slot < self.capacity
            slot, source = slot[hit], source[hit]
            # Two new samples drawing one slot: the later one wins, as in the sequential algorithm.
            last = torch.zeros(self.capacity, dtype=torch.long).fill_(-1).scatter_reduce(
                0, slot, source, reduce="amax")
            slot = torch.nonzero(last >= 0).squeeze(1)
            for f in _FIELDS:
                getattr(self, f)[slot] = new[f][last[slot]]
        self.seen += k
        self._groups = None

    def groups(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sample indices sorted by map, and each map's first position and count in that order.

        Shapes:
            -> order [S], start [M], count [M] (``M`` registered maps)
        """
        if self._groups is None:
            order = torch.argsort(self.map_id, stable=True)
            count = torch.bincount(self.map_id.long(), minlength=len(self.names))
            start = torch.cumsum(count, 0) - count
            self._groups = (order, start, count)
        return self._groups

    def state_dict(self) -> dict:
        """Tensors and plain values only, so ``torch.load(weights_only=True)`` reads it back."""
        return {"capacity": self.capacity, "seen": self.seen, "maps": list(self._geometry),
                **{f: getattr(self, f).clone() for f in _FIELDS}}

    @classmethod
    def from_state_dict(cls, state: dict) -> DemoSet:
        data = cls(int(state["capacity"]))
        data.seen = int(state["seen"])
        for m in state["maps"]:
            data._add_map(m["name"], int(m["width"]), int(m["height"]), m["obstacles"])
        for f in _FIELDS:
            setattr(data, f, state[f].clone())
        return data


class MixturePolicy:
    """``β π* + (1 − β) π̂``: each agent, at each step, follows the expert with probability β."""

    name = "dagger-mixture"

    def __init__(self, expert: Callable, learner: Callable, beta: float, generator: torch.Generator):
        self.world = expert.world
        self.expert, self.learner, self.beta, self.generator = expert, learner, beta, generator

    def __call__(self, positions: torch.Tensor, goal_ids: torch.Tensor) -> torch.Tensor:
        if self.beta >= 1:
            return self.expert(positions, goal_ids)
        if self.beta <= 0:
            return self.learner(positions, goal_ids)
        pick = torch.rand(goal_ids.shape, generator=self.generator, dtype=torch.float64) < self.beta
        return torch.where(pick.unsqueeze(-1), self.expert(positions, goal_ids), self.learner(positions, goal_ids))


class StateRecorder:
    """An ``on_step`` hook for :func:`sim.episode.rollout`: labels visited states with ``π*``.

    Keeps the alive agents standing on a free block (off the grid the net answers ``v̄`` and has
    nothing to learn) at every ``every``-th step.
    """

    def __init__(self, world: World, expert: ExpertPolicy, every: int):
        self.world, self.expert, self.every = world, expert, every
        self._t = 0
        self._parts: list[Samples] = []

    def __call__(self, positions: torch.Tensor, goal_ids: torch.Tensor, alive: torch.Tensor) -> None:
        t, self._t = self._t, self._t + 1
        if t % self.every:
            return
        block, offset = self.world.grid.locate(positions)
        keep = alive & (block >= 0)
        if not keep.any():
            return
        x, g = positions[keep], goal_ids[keep]
        v_bar = self.world.graph.sp(x, g, self.world.v_max)
        target = self.expert(x, g)
        self._parts.append(Samples(block[keep], offset[keep].float(), v_bar.float(), target.float()))

    def samples(self) -> Samples:
        return Samples.cat(self._parts)


def collect(scenario: Scenario, policy: Callable[[World, ExpertPolicy], Callable], seeds: Sequence[int],
            every: int, horizon: int | None = None) -> tuple[Samples, EpisodeResult, World]:
    """Roll out one scenario (``len(seeds)`` environments batched) and label the visited states.

    Args:
        policy: ``(world, expert) -> policy`` to roll out (the expert is the one that labels).
        every: record every n-th step.
        horizon: override of the scenario's horizon.

    Returns:
        The labelled samples, the episode's metrics and the world it ran in.
    """
    scenario = with_horizon(scenario, horizon)
    world = World.for_scenario(scenario)
    expert = ExpertPolicy(world)
    recorder = StateRecorder(world, expert, every)
    result = rollout(world, scenario, policy(world, expert), seeds, EpisodeConfig(), on_step=recorder)
    return recorder.samples(), result, world
