"""Benchmark our navigator against ORCA (RVO2, via ``pyrvo``) on the same episodes (a script).

Run: ``.venv/bin/python bench/bench_sim.py [--threads 1]``. Needs the bench-only
dependency ``pyrvo`` (bench/README.md); without it only our side is reported.

Both navigators run inside the one :func:`sim.episode.rollout`: same scenario, same seeds, so
the same spawn jitter and group order, the same deletion on arrival, the same baseline
shortest-path desired velocities (``BaselinePolicy``, i.e. ``world.graph.sp``) and the same
metrics. Only ``simulator=`` differs: ours, or :class:`OrcaNavigator`, an adapter with our
``step(CrowdState, desired) -> CrowdState`` contract around ``E`` RVO2 simulators (RVO2 has no
batch: one ``RVOSimulator`` per environment, looped). Overlaps are measured by rollout with the
same tolerance for both (pairs closer than ``2r − 1e-6``); wall and obstacle clearance along
each ORCA step is measured with our ``Simulator.clearance``.

Prints machine info, the command, and Markdown tables: agent-steps per second for 1×40,
20×40 and 1×240 (navigator step alone, and the whole episode loop), and Circle / Blocks
(``scenarios/examples``) with steps until every agent has arrived.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
import torch
from shapely.geometry.polygon import orient

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim import BaselinePolicy, CrowdState, Scenario, Simulator, World, load, make_simulator, rollout  # noqa: E402
from _machine import machine_info  # noqa: E402

try:
    import pyrvo
except ImportError:  # bench-only dependency
    pyrvo = None


@dataclass(frozen=True, kw_only=True)
class OrcaConfig:
    """RVO2 agent parameters in our units (blocks, steps; RVO2 ``timeStep`` = 1 step).

    Attributes:
        neighbor_dist: agents farther apart than this are ignored. It must exceed what two
            agents can close within the horizon, ``2·v_max·time_horizon + 2r`` (4.6 blocks).
        max_neighbors: nearest agents considered (RVO2's examples use 10).
        time_horizon: steps over which ORCA avoids other agents: 10 steps = 2 blocks at v_max.
        time_horizon_obst: steps over which it avoids obstacles: 5 steps = 1 block at v_max,
            half the agent horizon so that agents still use the 2-block streets.
    """

    neighbor_dist: float = 5.0
    max_neighbors: int = 10
    time_horizon: float = 10.0
    time_horizon_obst: float = 5.0


def orca_obstacles(spec: Scenario) -> list[list[tuple[float, float]]]:
    """RVO2 obstacle polygons: touching rectangles merged, counter-clockwise; map edge clockwise.

    RVO2 treats a counter-clockwise polygon as solid and a clockwise one as a boundary that
    keeps agents inside (its "negative obstacle"). Merging touching rectangles first keeps
    RVO2 from seeing the shared inner edges as walls with corners agents could slide into.
    """
    polygons = []
    rects = spec.obstacle_array()
    if len(rects):
        merged = shapely.union_all(shapely.box(*rects.T))
        for poly in getattr(merged, "geoms", [merged]):
            poly = orient(poly, 1.0)  # exterior counter-clockwise, holes clockwise
            polygons.append(list(poly.exterior.coords)[:-1])
            # A hole is free space walled in by buildings: RVO2 wants it as a clockwise boundary.
            polygons.extend(list(hole.coords)[:-1] for hole in poly.interiors)
    w, h = spec.width, spec.height
    polygons.append([(0.0, 0.0), (0.0, h), (w, h), (w, 0.0)])
    return polygons


class OrcaNavigator:
    """ORCA behind our navigator interface: ``step(CrowdState, desired) -> CrowdState``.

    Every environment has one ``RVOSimulator`` with one RVO2 agent per slot, created once; a
    dead slot's agent is parked far outside the map (RVO2 cannot remove one agent), and a
    spawn moves it back. Each step writes position, velocity and preferred velocity of every
    alive agent, calls ``do_step`` and reads positions and velocities back (RVO2 is float32).

    Attributes:
        nav_s / orca_s: seconds in ``step`` (bindings included) / in ``do_step`` alone.
        agent_steps: alive agents summed over steps.
        min_wall: smallest wall/obstacle clearance along any step, by our ``Simulator.clearance``.
    """

    def __init__(self, spec: Scenario, n_env: int, checker: Simulator, config: OrcaConfig = OrcaConfig()):
        r, v_max = spec.agent.radius, spec.agent.v_max
        self.n_slots, self.checker = spec.max_agents, checker
        polygons = orca_obstacles(spec)
        self.sims = []
        for _ in range(n_env):
            sim = pyrvo.RVOSimulator(1.0, config.neighbor_dist, config.max_neighbors, config.time_horizon,
                                     config.time_horizon_obst, r, v_max)
            for poly in polygons:
                sim.add_obstacle(poly)
            sim.process_obstacles()
            for k in range(self.n_slots):
                sim.add_agent(self._park(k))
            self.sims.append(sim)
        self.was_alive = np.zeros((n_env, self.n_slots), dtype=bool)
        self.nav_s = self.orca_s = 0.0
        self.agent_steps = 0
        self.min_wall = math.inf

    def _park(self, k: int) -> tuple[float, float]:
        # Far from the map and 20 blocks apart, so parked agents see no one.
        return (-1000.0 - 20.0 * k, -1000.0)

    def step(self, state: CrowdState, desired: torch.Tensor) -> CrowdState:
        start = time.perf_counter()
        alive = state.alive.numpy()
        pos, vel, want = state.positions.tolist(), state.velocities.tolist(), desired.tolist()
        new_pos, new_vel = [row[:] for row in pos], [row[:] for row in vel]
        orca = 0.0
        for e, sim in enumerate(self.sims):
            slots = np.flatnonzero(alive[e]).tolist()
            for k in np.flatnonzero(self.was_alive[e] & ~alive[e]).tolist():
                sim.set_agent_position(k, self._park(k))
                sim.set_agent_velocity(k, (0.0, 0.0))
                sim.set_agent_pref_velocity(k, (0.0, 0.0))
            for k in slots:
                sim.set_agent_position(k, pos[e][k])
                sim.set_agent_velocity(k, vel[e][k])
                sim.set_agent_pref_velocity(k, want[e][k])
            t0 = time.perf_counter()
            sim.do_step()
            orca += time.perf_counter() - t0
            for k in slots:
                new_pos[e][k] = list(sim.get_agent_position(k).to_tuple())
                new_vel[e][k] = list(sim.get_agent_velocity(k).to_tuple())
        self.was_alive = alive.copy()
        after = CrowdState(positions=torch.tensor(new_pos, dtype=torch.float64),
                           velocities=torch.tensor(new_vel, dtype=torch.float64), alive=state.alive)
        self.nav_s += time.perf_counter() - start
        self.orca_s += orca
        self.agent_steps += int(alive.sum())
        # Outside the timing: an independent check that ORCA kept out of walls and obstacles.
        self.min_wall = min(self.min_wall, float(self.checker.clearance(state, after)[1].min()))
        return after


class TimedNavigator:
    """Our navigator, timed the same way as :class:`OrcaNavigator` (same attributes)."""

    def __init__(self, sim: Simulator):
        self.sim = sim
        self.nav_s = 0.0
        self.orca_s = math.nan
        self.agent_steps = 0
        self.min_wall = math.inf

    def step(self, state: CrowdState, desired: torch.Tensor) -> CrowdState:
        start = time.perf_counter()
        after = self.sim.step(state, desired)
        self.nav_s += time.perf_counter() - start
        self.agent_steps += int(state.alive.sum())
        self.min_wall = min(self.min_wall, float(self.sim.clearance(state, after)[1].min()))
        return after


@dataclass(frozen=True)
class Run:
    navigator: str
    episode_s: float
    nav: TimedNavigator | OrcaNavigator
    metrics: list
    all_arrived: list[int | None]  # per env: steps until every agent of the scenario arrived


def run(spec: Scenario, world: World, seeds: list[int], navigator: str) -> Run:
    """One rollout of ``len(seeds)`` environments with ``"ours"`` or ``"orca"``."""
    ours = make_simulator(world, spec)
    nav = TimedNavigator(ours) if navigator == "ours" else OrcaNavigator(spec, len(seeds), ours)
    total = sum(g.count for g in spec.groups) if all(g.count for g in spec.groups) else None
    arrived_at: list[int | None] = [None] * len(seeds)
    step = [0]

    def watch(positions, goal_ids, alive):
        # Called before step t's move: nobody alive at t > 0 means all arrived after t steps.
        t = step[0]
        if total is not None and t > 0:
            for e in np.flatnonzero(~alive.any(1).numpy()).tolist():
                arrived_at[e] = t if arrived_at[e] is None else arrived_at[e]
        step[0] += 1

    start = time.perf_counter()
    result = rollout(world, spec, BaselinePolicy(world), seeds=seeds, simulator=nav, on_step=watch)
    elapsed = time.perf_counter() - start
    for e, m in enumerate(result.metrics):
        if total is not None and arrived_at[e] is None and m.delivered == total:
            arrived_at[e] = spec.horizon  # the last arrivals came at the very last step
    return Run(navigator, elapsed, nav, result.metrics, arrived_at)


def machine() -> str:
    return machine_info(f"pyrvo {pyrvo_version()}" if pyrvo else "pyrvo not installed")


def pyrvo_version() -> str:
    from importlib.metadata import version
    return version("pyrvo")


def with_max_agents(spec: Scenario, max_agents: int) -> Scenario:
    """The scenario with more agent slots (full horizons only: a shorter one can leave no agent
    eligible for ``R``, DESIGN §8)."""
    return spec.model_copy(update={"max_agents": max_agents})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch threads (pyrvo is single-threaded)")
    parser.add_argument("--small", default="scenarios/test_v1/test-000.json", help="scenario for 1x40 and 20x40")
    parser.add_argument("--large", default="scenarios/test_v1/test-016.json", help="32x32 scenario for 1x240")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    navigators = ["ours"] + (["orca"] if pyrvo else [])
    print(f"machine: {machine()}")
    print(f"command: {' '.join([Path(sys.executable).name] + sys.argv)}")
    config = OrcaConfig()
    print(f"ORCA: timeStep 1, maxSpeed v_max, radius r, neighborDist {config.neighbor_dist}, maxNeighbors "
          f"{config.max_neighbors}, timeHorizon {config.time_horizon}, timeHorizonObst {config.time_horizon_obst}")

    small = load(ROOT / args.small)
    large = with_max_agents(load(ROOT / args.large), 240)
    cases = [("1×40", small, [0]), ("20×40", small, list(range(20))), ("1×240", large, [0])]
    print("\n| E×N | scenario | navigator | agent-steps | mean alive | navigator agent-steps/s "
          "| (ORCA do_step alone) | episode agent-steps/s | delivered | stuck | overlaps | min separation "
          "| min wall clearance |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for label, spec, seeds in cases:
        world = World.for_scenario(spec)
        for name in navigators:
            out = run(spec, world, seeds, name)
            n = out.nav
            alone = f"{n.agent_steps / n.orca_s:,.0f}" if name == "orca" else "-"
            ms = out.metrics
            print(f"| {label} | {spec.name} ({spec.width}×{spec.height}, T={spec.horizon}) | {name} "
                  f"| {n.agent_steps:,} | {n.agent_steps / (spec.horizon * len(seeds)):.1f} "
                  f"| {n.agent_steps / n.nav_s:,.0f} | {alone} | {n.agent_steps / out.episode_s:,.0f} "
                  f"| {sum(m.delivered for m in ms)} | {sum(m.stuck for m in ms)} "
                  f"| {sum(m.collisions for m in ms)} | {min(m.min_separation for m in ms):.6f} "
                  f"| {n.min_wall:.6f} |", flush=True)

    print("\n| example | navigator | agents | steps until all arrived (horizon) | delivered | stuck "
          "| overlaps | min separation | min wall clearance |\n|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for path in sorted((ROOT / "scenarios" / "examples").glob("rvo-*.json")):
        spec = load(path)
        world = World.for_scenario(spec)
        for name in navigators:
            out = run(spec, world, [0], name)
            m, when = out.metrics[0], out.all_arrived[0]
            print(f"| {spec.name} | {name} | {sum(g.count for g in spec.groups)} "
                  f"| {when if when is not None else 'not all'} ({spec.horizon}) | {m.delivered} | {m.stuck} "
                  f"| {m.collisions} | {m.min_separation:.6f} | {out.nav.min_wall:.6f} |", flush=True)
    print("\noverlaps: agent pairs closer than 2r − 1e-6, summed over steps (rollout's check). "
          "min wall clearance: along each step's motion, feasible means ≥ r = 0.3.")


if __name__ == "__main__":
    main()
