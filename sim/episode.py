"""Episodes (paper §V-A, DESIGN §7): seed agents at group starts, step, delete on arrival, measure.

One call runs ``E`` environments of the same scenario as one batched simulation; environment
``e`` draws all its randomness (spawn jitter and the order in which groups try to spawn) from
``seeds[e]`` alone, so a run is reproducible bit for bit and does not depend on what else is in
the batch. :class:`Episode` holds the one copy of the spawn / step / arrive / stuck logic and
advances a step at a time (the viewer steps it live); :func:`rollout` runs it to the horizon and
is the one loop that evaluation, imitation learning and evolution strategies share. Per-step
observers are hooks, not code inside the loop.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

import sim._episode_kernel as episode_kernel
from sim.crowd import CrowdState, NavigatorConfig, Simulator
from sim.maps import Scenario
from sim.metrics import EpisodeMetrics, eligible, fraction_of_travel, soft_min
from sim.rules import ask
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
    """Positions per step for playback, and counts per step for plots over time.

    Shapes: positions [T+1, E, N, 2], alive/group [T+1, E, N]; delivered/stuck [T+1, E]: agents
    delivered up to each step, and agents stuck at it (as the ``stuck`` metric, judged then).
    """

    positions: np.ndarray
    alive: np.ndarray
    group: np.ndarray
    delivered: np.ndarray | None = None
    stuck: np.ndarray | None = None


@dataclass(frozen=True)
class EpisodeResult:
    metrics: list[EpisodeMetrics]
    trajectory: Trajectory | None = None
    agent_f: list[np.ndarray] = field(default_factory=list)  # per env: F of the eligible agents
    born_f: list[np.ndarray] = field(default_factory=list)  # per env: F of every agent born, eligible or not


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
    report carries it: exact over every pair (a sort-and-sweep in x), in a compiled loop (``sim._episode_kernel``).

    Shapes:
        pos: [E, N, 2], alive: [E, N] -> [E], [E]
    """
    best, close = episode_kernel.separation(pos.detach().numpy(), alive.numpy(), float(limit))
    return torch.from_numpy(best), torch.from_numpy(close)


class Episode:
    """One batched episode that advances a step at a time: ``E`` environments of one scenario.

    :func:`rollout` is ``Episode(...)``, :meth:`step` ``scenario.horizon`` times, :meth:`result`;
    the viewer steps one live and may swap :attr:`policy` between steps (the next step asks the
    new one). All randomness is drawn at construction, per environment from its own seed.

    Args:
        world: the scenario's world (its goals are registered here if missing).
        scenario: the scenario; its ``horizon`` bounds the steps.
        policy: ``(positions [E, N, 2], goal_ids [E, N]) -> desired velocities [E, N, 2]``; a
            ``timed`` one is also given the step (:func:`sim.rules.ask`).
        seeds: one seed per environment.
        config: episode settings.
        simulator: the navigator (default: one built for the scenario).
        on_step: called after each step's policy query with ``(positions, goal_ids, alive)``.

    Attributes:
        t: steps taken.
        positions: [E, N, 2] float64; alive, group: [E, N] (slots of dead agents keep stale values).
        desired: [E, N, 2] the last step's policy velocities (0 for dead slots; zeros before a step).
        goal_ids: [G] world goal id of each group.
    """

    def __init__(self, world: World, scenario: Scenario, policy: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
                 seeds: Sequence[int], config: EpisodeConfig = EpisodeConfig(), simulator: Simulator | None = None,
                 on_step: StepHook | None = None):
        self.world, self.scenario, self.policy, self.config, self.on_step = world, scenario, policy, config, on_step
        self.sim = simulator or make_simulator(world, scenario)
        n_env, n_slots, horizon = len(seeds), scenario.max_agents, scenario.horizon
        r = scenario.agent.radius
        starts = torch.tensor([g.start for g in scenario.groups], dtype=torch.float64)  # [G, 2]
        self.goal_ids = world.add_goals(np.array([g.goal for g in scenario.groups], dtype=np.float64))  # [G]
        self._goal_blocks = world.grid.locate(world.goals[self.goal_ids])[0]  # [G]
        self._cap = torch.tensor([g.count or horizon * n_slots for g in scenario.groups])  # [G]
        n_groups = len(starts)

        # All randomness up front, per environment from its own seed. Environments that share a
        # seed (ES: common random numbers, all B candidates of a scenario) share every draw, so
        # the draws and what follows from them are made once per distinct seed (U of them).
        distinct, env_seed = np.unique(np.asarray([int(s) for s in seeds], dtype=np.int64), return_inverse=True)
        n_seeds = len(distinct)
        jitter = torch.empty((n_seeds, horizon, n_groups, 2), dtype=torch.float64)
        order = torch.empty((n_seeds, horizon, n_groups), dtype=torch.long)
        for u, s in enumerate(distinct):
            gen = torch.Generator().manual_seed(int(s))
            unit = torch.rand((horizon, n_groups, 2), generator=gen, dtype=torch.float64)
            jitter[u] = (unit * 2 - 1) * config.spawn_jitter
            order[u] = torch.argsort(torch.rand((horizon, n_groups), generator=gen), dim=-1)
        spots = starts + jitter  # [U, T, G, 2]
        clear = _clearance(spots, scenario) >= r
        spots = torch.where(clear.unsqueeze(-1), spots, starts.expand_as(spots))
        spot_sd = world.graph.sd(spots, self.goal_ids.expand(spots.shape[:-1]))  # [U, T, G]

        # Candidates in each environment's own order of groups, per step: the k-th group to try,
        # its spot and SD, and which earlier spots of the same step it is too close to.
        rank_spots = spots.gather(2, order.unsqueeze(-1).expand_as(spots))  # [U, T, G, 2]
        between = torch.linalg.vector_norm(rank_spots.unsqueeze(-2) - rank_spots.unsqueeze(-3), dim=-1)
        env = torch.from_numpy(env_seed.reshape(-1))  # [E]: the distinct seed of each environment
        self._order = order[env]  # [E, T, G]
        self._rank_spots = rank_spots[env]  # [E, T, G, 2]
        self._rank_sd = spot_sd.gather(2, order)[env]  # [E, T, G]
        self._clash = (between < 2 * r).tril(-1)[env]  # [E, T, G, G]

        self.t = 0
        self.positions = torch.zeros((n_env, n_slots, 2), dtype=torch.float64)
        self.velocities = torch.zeros_like(self.positions)
        self.desired = torch.zeros_like(self.positions)
        self.alive = torch.zeros((n_env, n_slots), dtype=torch.bool)
        self.group = torch.zeros((n_env, n_slots), dtype=torch.long)
        self._birth = torch.zeros((n_env, n_slots), dtype=torch.long)
        self._sd0 = torch.ones((n_env, n_slots), dtype=torch.float64)
        self._best = torch.zeros_like(self._sd0)
        self._last_progress = torch.zeros_like(self._birth)
        self._spawned = torch.zeros((n_env, n_groups), dtype=torch.long)
        self._done: list[tuple[torch.Tensor, ...]] = []  # (env, birth, sd0, arrival step) of arrived agents
        self._min_sep = torch.full((n_env,), torch.inf, dtype=torch.float64)
        self._collisions = torch.zeros(n_env, dtype=torch.long)
        self._frames = [] if config.record else None
        self._delivered = torch.zeros(n_env, dtype=torch.long)  # so far: the counts over time

    @property
    def finished(self) -> bool:
        """True once ``scenario.horizon`` steps were taken (the spawn draws end there)."""
        return self.t >= self.scenario.horizon

    @property
    def state(self) -> CrowdState:
        return CrowdState(positions=self.positions, velocities=self.velocities, alive=self.alive)

    def step(self) -> None:
        """Spawn, query the policy, move everyone collision-free, delete arrivals, track progress."""
        if self.finished:
            raise RuntimeError(f"episode is over: all {self.scenario.horizon} steps were taken")
        t, config, world, r = self.t, self.config, self.world, self.scenario.agent.radius
        pos, vel, alive, group = self.positions, self.velocities, self.alive, self.group
        # Spawning writes into the slots in place; ``alive`` is a new tensor each step, since a
        # hook may keep the one it was handed.
        alive = alive.clone()
        episode_kernel.spawn(
            t, 2 * r, self._order.numpy(), self._rank_spots.numpy(), self._rank_sd.numpy(), self._clash.numpy(),
            self._cap.numpy(), pos.numpy(), vel.numpy(), alive.numpy(), group.numpy(), self._birth.numpy(),
            self._sd0.numpy(), self._best.numpy(), self._last_progress.numpy(), self._spawned.numpy())

        gid = self.goal_ids[group]
        desired = torch.where(alive.unsqueeze(-1), ask(self.policy, pos, gid, t), 0.0)
        if self.on_step is not None:
            self.on_step(pos, gid, alive)
        state = self.sim.step(CrowdState(positions=pos, velocities=vel, alive=alive), desired)
        pos, vel = state.positions.clone(), state.velocities.clone()
        sep, overlaps = _separation(pos, alive, 2 * r - 1e-6)
        self._min_sep = torch.minimum(self._min_sep, sep)
        self._collisions += overlaps

        arrived = alive & (world.grid.locate(pos)[0] == self._goal_blocks[group])
        if arrived.any():
            e_a, s_a = torch.nonzero(arrived, as_tuple=True)
            self._done.append((e_a, self._birth[e_a, s_a], self._sd0[e_a, s_a], torch.full_like(e_a, t + 1)))
            alive = alive & ~arrived
        if (t + 1) % config.check_every == 0:
            sd = world.graph.sd(pos, gid)
            improved = alive & (sd < self._best - config.progress)
            self._best = torch.where(improved, sd, self._best)
            self._last_progress = torch.where(improved, t + 1, self._last_progress)
        self._delivered += arrived.sum(1)
        self.positions, self.velocities, self.alive, self.desired, self.t = pos, vel, alive, desired, t + 1
        if self._frames is not None:
            self._frames.append((pos.clone(), alive.clone(), group.clone(), *self.counts()))

    def counts(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Agents delivered so far and agents stuck now (as the ``stuck`` metric judges them now):
        the counts a recorded :class:`Trajectory` keeps per step, and the viewer plots live.

        Shapes: -> delivered [E], stuck [E] int64
        """
        stuck = (self.alive & (self.t - self._last_progress >= self.config.stuck_window)).sum(1)
        return self._delivered.clone(), stuck

    def result(self) -> EpisodeResult:
        """Metrics per environment of the steps taken so far, as if the horizon ended now.

        Returns:
            Metrics per environment, and the trajectory if ``config.record`` (None before a step).
        """
        sd_end = self.world.graph.sd(self.positions, self.goal_ids[self.group])
        stuck = (self.alive & (self.t - self._last_progress >= self.config.stuck_window)).sum(1)
        return _summarise(len(self._spawned), self.t, self.scenario.agent.v_max, self._done, self.alive,
                          self._birth, self._sd0, sd_end, stuck, self._min_sep, self._collisions,
                          self._frames or None, self._spawned)


def rollout(
    world: World,
    scenario: Scenario,
    policy: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    seeds: Sequence[int],
    config: EpisodeConfig = EpisodeConfig(),
    simulator: Simulator | None = None,
    on_step: StepHook | None = None,
) -> EpisodeResult:
    """Run one episode per seed, all environments batched, for the scenario's horizon.

    Args:
        world: the scenario's world (its goals are registered here if missing).
        policy: ``(positions [E, N, 2], goal_ids [E, N]) -> desired velocities [E, N, 2]``; a
            ``timed`` one is also given the step (:func:`sim.rules.ask`).
        seeds: one seed per environment.
        on_step: called after each step's policy query with ``(positions, goal_ids, alive)``;
            imitation learning uses it to collect visited states.

    Returns:
        Metrics per environment, and the trajectory if ``config.record``.
    """
    episode = Episode(world, scenario, policy, seeds, config, simulator, on_step)
    for _ in range(scenario.horizon):
        episode.step()
    return episode.result()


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
    metrics, agent_f, born_f = [], [], []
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
        born_f.append(f[envs == e].numpy())
    trajectory = None
    if frames is not None:
        pos0 = torch.zeros_like(frames[0][0])
        trajectory = Trajectory(
            positions=torch.stack([pos0] + [f[0] for f in frames]).numpy(),
            alive=torch.stack([torch.zeros_like(frames[0][1])] + [f[1] for f in frames]).numpy(),
            group=torch.stack([frames[0][2]] + [f[2] for f in frames]).numpy(),
            delivered=torch.stack([torch.zeros_like(frames[0][3])] + [f[3] for f in frames]).numpy(),
            stuck=torch.stack([torch.zeros_like(frames[0][4])] + [f[4] for f in frames]).numpy(),
        )
    return EpisodeResult(metrics=metrics, trajectory=trajectory, agent_f=agent_f, born_f=born_f)
