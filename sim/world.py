"""A map made ready for agents: blocks, visibility graph and registered goals, built once.

Every policy is bound to a :class:`World`; its per-step queries take agent positions and goal
*ids* (indices into ``World.goals``), so per-goal tables are looked up, never rebuilt.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from sim.blocks import BlockGrid
from sim.maps import Map
from sim.paths import VisibilityGraph


@dataclass
class World:
    """Static data of one map for one agent radius.

    Attributes:
        spec: the validated map (or scenario).
        radius, v_max: agent parameters the tables were built for.
        grid: the block network.
        graph: the visibility graph over radius-inflated corners.
        goals: [G, 2] float64 registered goal points, in id order.
    """

    spec: Map
    radius: float
    v_max: float
    grid: BlockGrid
    graph: VisibilityGraph
    goals: torch.Tensor = field(default_factory=lambda: torch.zeros((0, 2), dtype=torch.float64))

    @classmethod
    def build(cls, spec: Map, radius: float = 0.3, v_max: float = 0.2) -> World:
        grid = BlockGrid.from_map(spec)
        graph = VisibilityGraph.build(spec.width, spec.height, spec.obstacle_array(), radius)
        return cls(spec=spec, radius=radius, v_max=v_max, grid=grid, graph=graph)

    @classmethod
    def for_scenario(cls, spec) -> World:
        """A world with the scenario's agent parameters and its group goals registered in order."""
        world = cls.build(spec, spec.agent.radius, spec.agent.v_max)
        world.add_goals(np.array([g.goal for g in spec.groups], dtype=np.float64))
        return world

    def add_goals(self, goals: np.ndarray) -> torch.Tensor:
        """Register goal points (idempotent per coordinate) and return their ids.

        Shapes:
            goals: [G, 2] -> ids [G] int64
        """
        ids = torch.as_tensor(self.graph.add_goals(np.asarray(goals, dtype=np.float64).reshape(-1, 2)))
        self.goals = torch.as_tensor(self.graph.goals)
        return ids


def clamp_speed(v: torch.Tensor, v_max: float, eps: float = 1e-9) -> torch.Tensor:
    """The paper's clamp ``v / max(1, (|v| + eps) / v_max)``.

    Shapes:
        v: [..., 2] -> [..., 2]
    """
    scale = torch.clamp((torch.linalg.vector_norm(v, dim=-1, keepdim=True) + eps) / v_max, min=1.0)
    return v / scale
