"""Episodes (paper §V-A, DESIGN §7): seed agents at group starts, step, delete on arrival, measure.

One call runs ``E`` environments of the same scenario as one batched simulation; environment
``e`` draws all its randomness (spawn jitter and the order in which groups try to spawn) from
``seeds[e]`` alone, so a run is reproducible bit for bit and does not depend on what else is in
the batch. :func:`rollout` is the one loop that evaluation, imitation learning and evolution
strategies share; per-step observers are hooks, not code inside the loop.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from sim.crowd import CrowdState, NavigatorConfig, Simulator
from sim.maps import Scenario
from sim.metrics import EpisodeMetrics, eligible, fraction_of_travel, soft_min
from sim.world import World


@dataclass(frozen=True, kw_only=True)
class EpisodeConfig:
    """Episode settings that a scenario file does not carry.

    Attributes:
        spawn_jitter: half-width of the uniform offset added to a group's start at each spawn, so
            that runs with different seeds differ (a jittered spot too close to a wall falls back
            to the start itself, which validation keeps clear).
        stuck_window: an agent alive at the end is stuck when it has not come ``progress``
            blocks closer to its goal within this many steps (DESIGN §8: 100).
        progress: see ``stuck_window``.
        check_every: steps between shortest-distance checks for the stuck count.
        record: keep positions per step for playback.
    """

    spawn_jitter: float = 0.1
    stuck_window: int = 100
    progress: float = 0.1
    check_every: int = 10
    record: bool = False


@dataclass(frozen=True)
class Trajectory:
    """Positions per step for playback. Shapes: positions [T+1, E, N, 2], alive/group [T+1, E, N]."""

    positions: np.ndarray
    alive: np.ndarray
    group: np.ndarray


@dataclass(frozen=True)
class EpisodeResult:
    metrics: list[EpisodeMetrics]
    trajectory: Trajectory | None = None
    agent_f: list[np.ndarray] = field(default_factory=list)  # per env: F of the eligible agents


StepHook = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], None]


def make_simulator(world: World, scenario: Scenario) -> Simulator:
    config = NavigatorConfig(radius=scenario.agent.radius, v_max=scenario.agent.v_max)
    return Simulator(scenario.width, scenario.height, scenario.obstacle_array(), config)


def _clearance(points: torch.Tensor, scenario: Scenario) -> torch.Tensor:
    """L∞ distance from points to the nearest wall or obstacle (0 inside an obstacle).

    L∞, as the navigator keeps it from obstacles (``sim.crowd``): a spawn spot is usable
    exactly when an agent could stand there.

    Shapes:
        points: [..., 2] -> [...]
    """
    size = torch.tensor([scenario.width, scenario.height], dtype=torch.float64)
    walls = torch.minimum(points, size - points).amin(-1)
    rects = torch.as_tensor(scenario.obstacle_array())
    if not len(rects):
        return walls
    q = points.unsqueeze(-2)
    closest = torch.minimum(torch.maximum(q, rects[:, :2]), rects[:, 2:])
    return torch.minimum(walls, (q - closest).abs().amax(-1).amin(-1))


def _separation(pos: torch.Tensor, alive: torch.Tensor, limit: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Smallest distance between two alive agents, and the number of pairs closer than ``limit``.

    An independent check of the navigator's guarantee, kept in the loop so that every metric
    report carries it: every pair, by brute force. Dead slots are parked far apart instead of
    masked (a masked select costs more than the distances on CPU).

    Shapes:
        pos: [E, N, 2], alive: [E, N] -> [E], [E]
    """
    n = pos.shape[1]
    with torch.inference_mode():  # nothing here needs autograd's bookkeeping
        park = torch.arange(n, dtype=pos.dtype).unsqueeze(1) * torch.tensor([-1e6, 1e6], dtype=pos.dtype) - 1e6
        q = torch.where(alive.unsqueeze(-1), pos, park)
        d = torch.cdist(q, q)
        d.diagonal(dim1=1, dim2=2).fill_(torch.inf)
        return d.amin((1, 2)).clone(), ((d < limit).sum((1, 2)) // 2).clone()


def _spawners(pos: torch.Tensor, alive: torch.Tensor, spots: torch.Tensor, allowed: torch.Tensor,
              clash: torch.Tensor | None, limit: float) -> torch.Tensor:
    """Which of a step's candidate spawns happen, candidates ranked in each environment's order.

    The result is exactly that of trying the candidates one by one: a spot must be ``limit``
    clear of every alive agent and of every earlier candidate that spawned (``clash``, None
    when no two spots of this step are that close), and spawns stop when the slots run out.

    Shapes:
        pos: [E, N, 2], alive: [E, N], spots: [E, G, 2], allowed: [E, G], clash: [E, G, G]
        (``clash[e, k, k']``: spot k is too close to an earlier spot k') -> [E, G] bool
    """
    dx = pos[..., 0].unsqueeze(1) - spots[..., 0].unsqueeze(2)  # [E, G, N]
    dy = pos[..., 1].unsqueeze(1) - spots[..., 1].unsqueeze(2)
    ok = allowed & ~(((dx * dx + dy * dy).sqrt() < limit) & alive.unsqueeze(1)).any(2)
    if clash is not None:
        for k in range(1, ok.shape[1]):
            ok[:, k] &= ~(clash[:, k, :k] & ok[:, :k]).any(1)
    # A candidate refused for lack of a slot leaves every later one without a slot too, so
    # the slot limit is a cut of the ranked list.
    room = alive.shape[1] - alive.sum(1, keepdim=True)
    return ok & (ok.cumsum(1) <= room)


def rollout(
    world: World,
    scenario: Scenario,
    policy: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    seeds: Sequence[int],
    config: EpisodeConfig = EpisodeConfig(),
    simulator: Simulator | None = None,
    on_step: StepHook | None = None,
) -> EpisodeResult:
    """Run one episode per seed, all environments batched.

    Args:
        world: the scenario's world (its goals are registered here if missing).
        policy: ``(positions [E, N, 2], goal_ids [E, N]) -> desired velocities [E, N, 2]``.
        seeds: one seed per environment.
        on_step: called after each step's policy query with ``(positions, goal_ids, alive)``;
            imitation learning uses it to collect visited states.

    Returns:
        Metrics per environment, and the trajectory if ``config.record``.
    """
    sim = simulator or make_simulator(world, scenario)
    n_env, n_slots, horizon = len(seeds), scenario.max_agents, scenario.horizon
    r, v_max = scenario.agent.radius, scenario.agent.v_max
    starts = torch.tensor([g.start for g in scenario.groups], dtype=torch.float64)  # [G, 2]
    goal_ids = world.add_goals(np.array([g.goal for g in scenario.groups], dtype=np.float64))  # [G]
    goal_blocks = world.block_of(world.goals[goal_ids])  # [G]
    cap = torch.tensor([g.count or horizon * n_slots for g in scenario.groups])  # [G]
    n_groups = len(starts)

    # All randomness up front, per environment from its own seed.
    jitter = torch.empty((n_env, horizon, n_groups, 2), dtype=torch.float64)
    order = torch.empty((n_env, horizon, n_groups), dtype=torch.long)
    for e, s in enumerate(seeds):
        gen = torch.Generator().manual_seed(int(s))
        jitter[e] = (torch.rand((horizon, n_groups, 2), generator=gen, dtype=torch.float64) * 2 - 1) * config.spawn_jitter
        order[e] = torch.argsort(torch.rand((horizon, n_groups), generator=gen), dim=-1)
    spots = starts + jitter  # [E, T, G, 2]
    clear = _clearance(spots, scenario) >= r
    spots = torch.where(clear.unsqueeze(-1), spots, starts.expand_as(spots))
    spot_sd = world.graph.sd(spots, goal_ids.expand(spots.shape[:-1]))  # [E, T, G]

    # Candidates in each environment's own order of groups, per step: the k-th group to try,
    # its spot and SD, and which earlier spots of the same step it is too close to.
    rank_spots = spots.gather(2, order.unsqueeze(-1).expand_as(spots))  # [E, T, G, 2]
    rank_sd = spot_sd.gather(2, order)  # [E, T, G]
    between = torch.linalg.vector_norm(rank_spots.unsqueeze(-2) - rank_spots.unsqueeze(-3), dim=-1)
    clash = (between < 2 * r).tril(-1)  # [E, T, G, G]
    may_clash = clash.flatten(2).any(2).any(0).tolist()  # [T]

    pos = torch.zeros((n_env, n_slots, 2), dtype=torch.float64)
    vel = torch.zeros_like(pos)
    alive = torch.zeros((n_env, n_slots), dtype=torch.bool)
    group = torch.zeros((n_env, n_slots), dtype=torch.long)
    birth = torch.zeros((n_env, n_slots), dtype=torch.long)
    sd0 = torch.ones((n_env, n_slots), dtype=torch.float64)
    best = torch.zeros_like(sd0)
    last_progress = torch.zeros_like(birth)
    spawned = torch.zeros((n_env, n_groups), dtype=torch.long)
    done: list[tuple[torch.Tensor, ...]] = []  # (env, birth, sd0, arrival step) of arrived agents
    min_sep = torch.full((n_env,), torch.inf, dtype=torch.float64)
    collisions = torch.zeros(n_env, dtype=torch.long)
    frames = [] if config.record else None

    for t in range(horizon):
        g_rank = order[:, t]  # [E, G]
        allowed = spawned.gather(1, g_rank) < cap[g_rank]
        spawn = _spawners(pos, alive, rank_spots[:, t], allowed, clash[:, t] if may_clash[t] else None, 2 * r)
        if bool(spawn.any()):
            e_s, k_s = torch.nonzero(spawn, as_tuple=True)  # by environment, then rank
            # The j-th spawner of an environment takes its j-th dead slot.
            nth = spawn.cumsum(1)[e_s, k_s].unsqueeze(1)
            s_s = torch.searchsorted((~alive).cumsum(1)[e_s], nth).squeeze(1)
            g_s = g_rank[e_s, k_s]
            pos[e_s, s_s] = rank_spots[e_s, t, k_s]
            vel[e_s, s_s] = 0.0
            alive = alive.index_put((e_s, s_s), torch.ones_like(e_s, dtype=torch.bool))  # hooks may keep the old
            group[e_s, s_s] = g_s
            birth[e_s, s_s] = t
            sd0[e_s, s_s] = best[e_s, s_s] = rank_sd[e_s, t, k_s]
            last_progress[e_s, s_s] = t
            spawned[e_s, g_s] += 1

        gid = goal_ids[group]
        desired = torch.where(alive.unsqueeze(-1), policy(pos, gid), 0.0)
        if on_step is not None:
            on_step(pos, gid, alive)
        state = sim.step(CrowdState(positions=pos, velocities=vel, alive=alive), desired)
        pos, vel = state.positions.clone(), state.velocities.clone()
        sep, overlaps = _separation(pos, alive, 2 * r - 1e-6)
        min_sep = torch.minimum(min_sep, sep)
        collisions += overlaps

        arrived = alive & (world.block_of(pos) == goal_blocks[group])
        if arrived.any():
            e_a, s_a = torch.nonzero(arrived, as_tuple=True)
            done.append((e_a, birth[e_a, s_a], sd0[e_a, s_a], torch.full_like(e_a, t + 1)))
            alive = alive & ~arrived
        if (t + 1) % config.check_every == 0:
            sd = world.graph.sd(pos, gid)
            improved = alive & (sd < best - config.progress)
            best = torch.where(improved, sd, best)
            last_progress = torch.where(improved, t + 1, last_progress)
        if frames is not None:
            frames.append((pos.clone(), alive.clone(), group.clone()))

    sd_end = world.graph.sd(pos, goal_ids[group])
    stuck = (alive & (horizon - last_progress >= config.stuck_window)).sum(1)
    return _summarise(n_env, horizon, v_max, done, alive, birth, sd0, sd_end, stuck, min_sep, collisions,
                      frames, spawned)


def _summarise(n_env, horizon, v_max, done, alive, birth, sd0, sd_end, stuck, min_sep, collisions, frames, spawned):
    cat = (lambda i: torch.cat([d[i] for d in done])) if done else (lambda i: torch.zeros(0, dtype=torch.long if i != 2 else torch.float64))
    a_env, a_birth, a_sd0, a_time = cat(0), cat(1), cat(2), cat(3)
    e_alive, s_alive = torch.nonzero(alive, as_tuple=True)
    envs = torch.cat([a_env, e_alive])
    births = torch.cat([a_birth, birth[e_alive, s_alive]])
    starts = torch.cat([a_sd0, sd0[e_alive, s_alive]])
    arrived = torch.cat([torch.ones_like(a_env, dtype=torch.bool), torch.zeros_like(e_alive, dtype=torch.bool)])
    ends = torch.cat([torch.zeros_like(a_sd0), sd_end[e_alive, s_alive]])
    f = fraction_of_travel(ends, starts, arrived)
    keep = eligible(births, starts, horizon, v_max)
    metrics, agent_f = [], []
    for e in range(n_env):
        m = (envs == e) & keep
        fe = f[m]
        ratio = ((a_time - a_birth) * v_max / a_sd0.clamp_min(1e-12))[a_env == e]
        metrics.append(EpisodeMetrics(
            R0=float(soft_min(fe, 0.0)), Rinf=float(soft_min(fe, float("inf"))),
            eligible=int(m.sum()), born=int(spawned[e].sum()), delivered=int((a_env == e).sum()),
            stuck=int(stuck[e]), time_ratio=float(ratio.mean()) if len(ratio) else float("nan"),
            collisions=int(collisions[e]), min_separation=float(min_sep[e]), steps=horizon,
        ))
        agent_f.append(fe.numpy())
    trajectory = None
    if frames is not None:
        pos0 = torch.zeros_like(frames[0][0])
        trajectory = Trajectory(
            positions=torch.stack([pos0] + [f[0] for f in frames]).numpy(),
            alive=torch.stack([torch.zeros_like(frames[0][1])] + [f[1] for f in frames]).numpy(),
            group=torch.stack([frames[0][2]] + [f[2] for f in frames]).numpy(),
        )
    return EpisodeResult(metrics=metrics, trajectory=trajectory, agent_f=agent_f)
