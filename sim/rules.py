"""Hand-made policies behind the common policy interface: baseline ``π^b`` and road-rule expert ``π*``.

A *policy* is bound to a :class:`~sim.world.World` once and then answers, every step,
``policy(positions, goal_ids) -> velocities`` for any batch shape (DESIGN §5). The learned
policy in ``model/`` implements the same interface.

The expert is DESIGN §5's routed road rule. On a road map every free 2×2 cell is a horizontal
road, a vertical road or a junction (a counter-clockwise roundabout); each block allows one or
two moves, and the allowed moves of all blocks form a directed block graph. At its block an
agent takes the allowed move whose successor is fewest hops from the goal's block (ties: the
lane or circulation move), at the speed of its shortest-path velocity, plus a pull toward the
lane's centre line.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from sim.blocks import BlockGrid, CellType
from sim.world import World, clamp_speed

LANE_CENTRING = 0.5  # DESIGN §5: c in π* = |v̄|·d + c·n

# Unit moves, indexed as in sim.blocks.DIRECTIONS: E, N, W, S.
_E, _N, _W, _S = 0, 1, 2, 3
_MOVES = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.int64)


class Policy(Protocol):
    """What the simulator asks every step.

    A time-dependent policy (a timed learned rule, DESIGN §12) has ``timed = True`` and is
    asked ``policy(positions, goal_ids, step=t)``, ``t`` the steps since the episode's start;
    every other policy is asked without the step (see :func:`ask`).

    Shapes:
        positions: [..., 2] float64, goal_ids: [...] int64 -> velocities [..., 2] float64
    """

    world: World

    def __call__(self, positions: torch.Tensor, goal_ids: torch.Tensor) -> torch.Tensor: ...


def ask(policy: Policy, positions: torch.Tensor, goal_ids: torch.Tensor, step: int) -> torch.Tensor:
    """The policy's velocities at ``step``: the one place a simulation passes its time on.

    Shapes:
        positions [..., 2] float64, goal_ids [...] -> [..., 2] float64
    """
    if getattr(policy, "timed", False):
        return policy(positions, goal_ids, step=step)
    return policy(positions, goal_ids)


class BaselinePolicy:
    """``π^b``: the shortest-path velocity, unmodulated."""

    name = "baseline"

    def __init__(self, world: World):
        self.world = world

    def __call__(self, positions: torch.Tensor, goal_ids: torch.Tensor) -> torch.Tensor:
        return clamp_speed(self.world.graph.sp(positions, goal_ids, self.world.v_max), self.world.v_max)


class NotARoadMapError(ValueError):
    """The expert is defined only on road maps (free space made of even-aligned 2×2 cells)."""


def allowed_moves(grid: BlockGrid, name: str = "map") -> np.ndarray:
    """Allowed moves per free block, in priority order (lane/circulation first, then exit).

    Returns:
        ``moves[b, k]`` is a direction index (E, N, W, S) or -1 where block ``b`` has no k-th move.

    Shapes:
        -> [B, 2] int64
    """
    types = grid.cell_types()
    if types is None:
        raise NotARoadMapError(f"map {name!r} is not a road map: the expert needs free space made "
                               "of 2×2 cells aligned to even coordinates")
    w, h = types.shape
    cell_free = np.pad(types != CellType.OBSTACLE, 1)
    i, j = grid.coords[:, 0], grid.coords[:, 1]
    a, c = i // 2, j // 2
    right, top = (i % 2).astype(bool), (j % 2).astype(bool)
    kind = types[a, c]
    moves = np.full((grid.count, 2), -1, dtype=np.int64)

    horizontal = kind == CellType.HORIZONTAL
    moves[horizontal, 0] = np.where(top[horizontal], _W, _E)  # drive on the right
    vertical = kind == CellType.VERTICAL
    moves[vertical, 0] = np.where(right[vertical], _N, _S)

    junction = kind == CellType.JUNCTION
    # Counter-clockwise circulation BL→BR→TR→TL and the exit each corner offers.
    corner = right.astype(int) + 2 * top.astype(int)  # BL 0, BR 1, TL 2, TR 3
    circulation = np.array([_E, _N, _S, _W])[corner]
    exit_dir = np.array([_S, _E, _W, _N])[corner]
    exit_cell = np.stack([a, c], axis=1) + 1 + _MOVES[exit_dir]  # +1 for the padding
    has_exit = cell_free[exit_cell[:, 0], exit_cell[:, 1]]
    moves[junction, 0] = circulation[junction]
    moves[junction & has_exit, 1] = exit_dir[junction & has_exit]
    return moves


def successors(grid: BlockGrid, moves: np.ndarray) -> np.ndarray:
    """Block reached by each allowed move (-1 where there is no move).

    Shapes:
        moves: [B, 2] -> [B, 2] int64
    """
    nb = grid.neighbours  # [B, 4] in E, N, W, S order, the same as the move indices
    succ = np.where(moves >= 0, np.take_along_axis(nb, np.maximum(moves, 0), axis=1), -1)
    if np.any((moves >= 0) & (succ < 0)):
        raise AssertionError("an allowed move leaves the free space: road-map cell types are inconsistent")
    return succ


def rule_graph(grid: BlockGrid, moves: np.ndarray) -> csr_matrix:
    """The directed block graph of allowed moves (edge b → successor)."""
    succ = successors(grid, moves)
    src, k = np.nonzero(succ >= 0)
    n = grid.count
    return csr_matrix((np.ones(len(src)), (src, succ[src, k])), shape=(n, n))


class ExpertPolicy:
    """``π*``: the routed road rule of DESIGN §5 (needs a road map)."""

    name = "expert"

    def __init__(self, world: World, centring: float = LANE_CENTRING):
        self.world = world
        self.centring = centring
        moves = allowed_moves(world.grid, world.spec.name)
        self._graph = rule_graph(world.grid, moves)
        # numpy tables: the rule runs on numpy views of the step's tensors (see __call__).
        self._moves = moves  # [B, 2]
        self._succ = successors(world.grid, moves)  # [B, 2]
        self._unit = np.asarray(_MOVES, dtype=np.float64)
        self._hops = np.zeros((0, world.grid.count))  # [G, B]

    def _hops_for(self) -> np.ndarray:
        """Hop distances to each registered goal's block, computed once per goal."""
        g = len(self.world.goals)
        if len(self._hops) < g:
            blocks = self.world.grid.locate(self.world.goals[len(self._hops):].numpy())[0]
            # One BFS per goal on the reversed graph: distance from every block *to* the goal.
            new = shortest_path(self._graph.T.tocsr(), unweighted=True, indices=np.maximum(blocks, 0))
            new[blocks < 0] = np.inf
            self._hops = np.concatenate([self._hops, new.reshape(-1, self.world.grid.count)])
        return self._hops

    def __call__(self, positions: torch.Tensor, goal_ids: torch.Tensor) -> torch.Tensor:
        """Rule-following velocities.

        Shapes:
            positions: [..., 2], goal_ids: [...] -> [..., 2]
        """
        hops = self._hops_for()
        v_bar = self.world.graph.sp(positions, goal_ids, self.world.v_max)
        speed = torch.linalg.vector_norm(v_bar, dim=-1, keepdim=True).numpy()
        block, centre_offset = self.world.grid.locate(positions)
        block = block.numpy()
        # The rule on numpy views of the same tensors: on a few hundred agents a numpy op costs
        # a microsecond or two where a torch op costs five. Same float operations, same order.
        pos, gid = positions.numpy(), goal_ids.numpy()
        b = np.maximum(block, 0)
        succ = self._succ.take(b, axis=0)  # [..., 2]
        h = hops[gid[..., None], np.maximum(succ, 0)]
        h[succ < 0] = np.inf
        take_exit = h[..., 1] < h[..., 0]  # ties keep the lane/circulation move
        d = self._unit.take(self._moves[b, take_exit.view(np.uint8)], axis=0)
        # Sideways offset to the centre line through the block centre along d.
        offset = -centre_offset.numpy()  # I(x) − x, exactly
        n = offset - (offset * d).sum(-1, keepdims=True) * d
        v = speed * d + self.centring * n
        off_grid = block < 0
        v[off_grid] = v_bar.numpy()[off_grid]  # off the block grid: fall back to v̄
        return clamp_speed(torch.from_numpy(v), self.world.v_max)
