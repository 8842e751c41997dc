"""An agent-centric GNN policy, the peer of the paper's Fig. FPS (bench-only, random weights).

After Li et al. 2020 ("Graph neural networks for decentralized multi-robot path planning") and
Ji et al. 2021 ("Decentralized multi-agent navigation ... GNN with router nodes"): every step each
agent encodes its own local observation, the agents exchange messages over the communication
graph of that step (agents within ``radius`` of each other) for ``rounds`` rounds, and a decoder
turns each agent's final state into a velocity:

    z⁰_i = Enc(o_i),   o_i = ((g_i − x_i) / size, v̄_i / v_max, occupancy patch around x_i)
    z^{l+1}_i = U_l(z^l_i, mean_{j ∈ N(i)} M_l(z^l_j, (x_j − x_i) / radius))
    v_i = clamp(Dec(z^L_i))

``N(i)`` is the radius graph capped at the ``max_neighbours`` nearest agents (Li et al. bound
the degree through the communication radius; a cap keeps the cost per agent fixed when a dense
benchmark packs many agents into one block). Unlike our environment-centric GRNN, nothing here
can be computed once per map: the graph, the observations and all ``rounds`` of messages depend
on where the agents are now, so all of it is per-step cost. ``v̄`` comes from the same
``world.graph.sp`` as ours, so the comparison is about the network, not the planner.

Sizes are chosen to match the GRNN's parameter count (about 12k, see :func:`model.grnn.parameter_count`),
not Li et al.'s CNN encoder (which is far larger and would only make the peer slower).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from model.grnn import MLP
from sim import World, clamp_speed
from sim.blocks import occupancy


@dataclass(frozen=True, kw_only=True)
class AgentGNNConfig:
    """Architecture of an :class:`AgentGNN`.

    Attributes:
        hidden: width of the encoder, messages, updates and decoder.
        rounds: message-passing rounds L per step (Li et al. use 2–3 filter taps).
        patch: side, in blocks, of the occupancy patch centred on the agent's block (odd).
        radius: communication radius in blocks.
        max_neighbours: at most this many nearest agents within ``radius``.
        dense_limit: up to this many agents the graph comes from a dense distance matrix; above
            it from a uniform grid of ``radius``-sized cells (memory and time linear in agents).
    """

    hidden: int = 32
    rounds: int = 2
    patch: int = 5
    radius: float = 2.0
    max_neighbours: int = 8
    dense_limit: int = 1000

    def __post_init__(self) -> None:
        if self.patch < 1 or self.patch % 2 == 0:
            raise ValueError(f"patch must be a positive odd integer, got {self.patch!r}")
        if self.rounds < 1 or self.hidden < 1 or self.max_neighbours < 1 or not self.radius > 0:
            raise ValueError("rounds, hidden, max_neighbours and radius must be positive")


def radius_graph(x: torch.Tensor, radius: float, k: int, dense_limit: int = 1000) -> torch.Tensor:
    """The ``k`` nearest other agents within ``radius`` of each agent, nearest first.

    Dense ``cdist`` + ``topk`` for up to ``dense_limit`` agents; above that a uniform grid of
    cells of side ``radius``: agents are sorted by cell, and each agent scans the 3×3 cells around
    its own (every agent within ``radius`` lies there), read as three column runs padded to the
    longest.

    Args:
        x: agent positions.
        radius: communication radius.
        k: neighbour cap.
        dense_limit: largest agent count for the dense path.

    Returns:
        neighbour ids, -1 where fewer than ``k`` agents are within ``radius``.

    Shapes:
        x [N, 2] -> [N, min(k, N - 1)] int64
    """
    n = len(x)
    k = min(k, n - 1)
    if k <= 0:
        return torch.full((n, max(k, 0)), -1, dtype=torch.long)
    if n <= dense_limit:
        d = torch.cdist(x, x)
        d.fill_diagonal_(torch.inf)
        dist, idx = torch.topk(d, k, dim=1, largest=False)
        return torch.where(dist <= radius, idx, -1)
    cell = torch.floor((x - x.min(0).values) / radius).long()  # [N, 2], all >= 0
    nx, ny = int(cell[:, 0].max()) + 1, int(cell[:, 1].max()) + 1
    cid = cell[:, 0] * ny + cell[:, 1]
    order = torch.argsort(cid)
    counts = torch.bincount(cid, minlength=nx * ny)
    # Cells are numbered column by column, so the three cells (cx + dx, cy - 1 … cy + 1) of one
    # column are one contiguous run of the sorted agents: three runs per agent, not nine cells.
    ends = torch.cumsum(counts, 0)
    starts = ends - counts
    dx = torch.tensor([-1, 0, 1])
    col = cell[:, 0:1] + dx  # [N, 3]
    lo = cell[:, 1:2].expand(-1, 3) - 1
    hi = lo + 2
    lo, hi = lo.clamp(min=0), hi.clamp(max=ny - 1)
    ok = (col >= 0) & (col < nx)
    colc = col.clamp(0, nx - 1)
    first = starts[colc * ny + lo]
    count = torch.where(ok, ends[colc * ny + hi] - first, 0)  # [N, 3]
    slot = torch.arange(int(count.max()))
    valid = slot < count[..., None]  # [N, 3, C]
    # Work in sorted order: a run is then a slice of ``xs``, and only the k picks map back.
    xs = x[order]
    rank = torch.empty_like(order)
    rank[order] = torch.arange(n)
    cand = (first[..., None] + slot).clamp(max=n - 1).reshape(n, -1)  # [N, 3·C] sorted ids
    d = torch.linalg.vector_norm(xs[cand] - x[:, None], dim=-1)
    d = torch.where(valid.reshape(n, -1) & (cand != rank[:, None]), d, torch.inf)
    k = min(k, d.shape[1])
    dist, pick = torch.topk(d, k, dim=1, largest=False)
    return torch.where(dist <= radius, order[cand.gather(1, pick)], -1)


class AgentGNN(nn.Module):
    """Encoder, ``rounds`` × (message, update) and decoder (see the module docstring).

    ``Enc``: FC h→ReLU→FC h→ReLU on ``o_i`` (2 + 2 + patch² inputs).
    ``M_l``: FC h→ReLU→FC h on ``(z_j, x_j − x_i)``; ``U_l``: FC h→ReLU on ``(z_i, mean message)``;
    a separate ``M_l``, ``U_l`` per round (Li et al.'s filter taps have their own weights).
    ``Dec``: FC h→ReLU→FC 2.
    """

    def __init__(self, config: AgentGNNConfig = AgentGNNConfig()):
        super().__init__()
        self.config = config
        h = config.hidden
        self.encoder = MLP((4 + config.patch ** 2, h, h), relu_last=True)
        self.messages = nn.ModuleList(MLP((h + 2, h, h), relu_last=False) for _ in range(config.rounds))
        self.updates = nn.ModuleList(MLP((2 * h, h), relu_last=True) for _ in range(config.rounds))
        self.decoder = MLP((h, h, 2), relu_last=False)

    def forward(self, obs: torch.Tensor, x: torch.Tensor, neighbours: torch.Tensor) -> torch.Tensor:
        """Velocities before the clamp.

        Args:
            obs: per-agent observations (:func:`observe`).
            x: agent positions (for the relative offsets of the messages).
            neighbours: the step's graph (:func:`radius_graph`), -1 where absent.

        Shapes:
            obs [N, 4 + patch²], x [N, 2], neighbours [N, K] -> [N, 2]
        """
        present = (neighbours >= 0).unsqueeze(-1).to(obs.dtype)  # [N, K, 1]
        nb = neighbours.clamp(min=0)
        rel = (x[nb] - x[:, None]) / self.config.radius  # [N, K, 2]
        degree = present.sum(1).clamp(min=1)
        z = self.encoder(obs)
        for message, update in zip(self.messages, self.updates):
            m = message(torch.cat([z[nb], rel], dim=-1)) * present  # [N, K, h]
            z = update(torch.cat([z, m.sum(1) / degree], dim=-1))
        return self.decoder(z)


class AgentGNNPolicy:
    """The peer behind our policy interface: ``policy(positions, goal_ids) -> velocities``.

    Every call does all of the agent-centric work of one step: ``SP``, the radius graph, the
    observations, the encoder, the message rounds and the decoder.
    """

    name = "agent-gnn"

    def __init__(self, world: World, net: AgentGNN):
        self.world, self.net = world, net
        self._dtype = next(net.parameters()).dtype
        p = net.config.patch // 2
        spec = world.spec
        occupied = torch.from_numpy(occupancy(spec.width, spec.height, spec.obstacle_array()))
        # Outside the map counts as occupied, so patches at the border need no clipping.
        self._occupied = torch.nn.functional.pad(occupied.to(self._dtype), (p, p, p, p), value=1.0)
        offsets = torch.arange(-p, p + 1)
        self._patch = torch.stack(torch.meshgrid(offsets, offsets, indexing="ij"), -1).reshape(-1, 2)  # [P², 2]
        self._size = float(max(spec.width, spec.height))

    def observe(self, positions: torch.Tensor, goal_ids: torch.Tensor, v_bar: torch.Tensor) -> torch.Tensor:
        """``o_i``: goal offset, ``v̄`` and the occupancy patch around the agent's block.

        Shapes:
            positions [N, 2] float64, goal_ids [N], v_bar [N, 2] -> [N, 4 + patch²]
        """
        world, p = self.world, self.net.config.patch // 2
        cell = torch.floor(positions).long()
        cell[:, 0].clamp_(0, world.spec.width - 1)
        cell[:, 1].clamp_(0, world.spec.height - 1)
        at = cell[:, None, :] + self._patch + p  # [N, P², 2] in padded coordinates
        patch = self._occupied[at[..., 0], at[..., 1]]
        goal = (world.goals[goal_ids] - positions) / self._size
        return torch.cat([goal.to(self._dtype), (v_bar / world.v_max).to(self._dtype), patch], dim=-1)

    def graph(self, positions: torch.Tensor) -> torch.Tensor:
        """The step's communication graph. Shapes: positions [N, 2] -> [N, K] int64."""
        c = self.net.config
        return radius_graph(positions.to(self._dtype), c.radius, c.max_neighbours, c.dense_limit)

    def __call__(self, positions: torch.Tensor, goal_ids: torch.Tensor) -> torch.Tensor:
        """Velocities for one step. Shapes: positions [N, 2] float64, goal_ids [N] -> [N, 2] float64."""
        world = self.world
        with torch.inference_mode():
            v_bar = world.graph.sp(positions, goal_ids, world.v_max)
            neighbours = self.graph(positions)
            obs = self.observe(positions, goal_ids, v_bar)
            v = self.net(obs, positions.to(self._dtype), neighbours)
        return clamp_speed(v.to(torch.float64), world.v_max)
