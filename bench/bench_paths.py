"""Benchmark ``sim.paths.VisibilityGraph`` on a 32x32 test map (a script, not a test).

Run: ``.venv/bin/python bench/bench_paths.py [--map scenarios/test_v1/test-016.json] [--reps 200]
[--threads 1] [--road-sides 16 32 64 128 --build-reps 3]`` (``--map synthetic`` uses a generated
Manhattan grid instead). Prints machine info, then one Markdown table: build time, the batched
hot path (``sp``, ``sd``) for 40 to 2,000 agents, the dense exact ``distance``, and as a peer in
the same run an independent shapely + networkx reference that answers one query at a time.
With ``--road-sides``, first a table of build times (wall and CPU, medians) on road maps of
2×2 buildings every 4 blocks (the service benchmark's upload maps), radius 0.3.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import networkx as nx
import numpy as np
import shapely
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim import VisibilityGraph  # noqa: E402
from sim.warmup import warm_up  # noqa: E402

SIZE = 32
RADIUS = 0.3
V_MAX = 0.2


def manhattan(seed: int = 0) -> np.ndarray:
    """Buildings of 2-4 blocks separated by 2-block roads, roads along the walls too.

    Returns:
        Obstacles ``(x0, y0, x1, y1)``. Shapes: -> [R, 4]
    """
    rng = np.random.default_rng(seed)

    def cuts() -> list[tuple[int, int]]:
        spans, at = [], 2
        while True:
            size = int(rng.integers(2, 5))
            if at + size > SIZE - 2:
                return spans
            spans.append((at, at + size))
            at += size + 2

    return np.array([[x0, y0, x1, y1] for x0, x1 in cuts() for y0, y1 in cuts()], dtype=np.float64)


class Reference:
    """Shapely mitre-buffer free polygon + networkx all-pairs Dijkstra; one query at a time."""

    def __init__(self, obstacles: np.ndarray, radius: float, width: int = SIZE, height: int = SIZE) -> None:
        blocked = shapely.union_all(shapely.buffer(shapely.box(*obstacles.T), radius, join_style="mitre"))
        self.free = shapely.box(radius, radius, width - radius, height - radius).difference(blocked)
        self.cover = self.free.buffer(1e-8, join_style="mitre")
        shapely.prepare(self.cover)
        self.nodes = np.unique(shapely.get_coordinates(self.free), axis=0)
        n = len(self.nodes)
        graph = nx.Graph()
        graph.add_nodes_from(range(n))
        for i in range(n):
            for j in range(i + 1, n):
                if self.cover.covers(shapely.LineString([self.nodes[i], self.nodes[j]])):
                    graph.add_edge(i, j, weight=float(np.linalg.norm(self.nodes[i] - self.nodes[j])))
        self.dist = np.full((n, n), np.inf)
        for i, lengths in nx.all_pairs_dijkstra_path_length(graph):
            for j, d in lengths.items():
                self.dist[i, j] = d

    def seen(self, p: np.ndarray) -> np.ndarray:
        lines = [shapely.LineString([p, q]) for q in self.nodes]
        ok = np.array([self.cover.covers(line) for line in lines])
        return np.where(ok, np.linalg.norm(self.nodes - p, axis=1), np.inf)

    def query(self, x: np.ndarray, g: np.ndarray) -> float:
        if not (self.cover.covers(shapely.Point(x)) and self.cover.covers(shapely.Point(g))):
            return np.inf
        if self.cover.covers(shapely.LineString([x, g])):
            return float(np.linalg.norm(g - x))
        return float((self.seen(x)[:, None] + self.dist + self.seen(g)[None]).min())


def median_ms(fn, reps: int) -> float:
    fn()
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def road_builds(sides: list[int], reps: int) -> None:
    """Build time of road maps (2×2 buildings on a 4-block pitch), one Markdown table."""
    print("\n| road map | obstacles | vertices | free blocks | non-NEVER pairs | build wall ms |"
          " build CPU ms |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for side in sides:
        corners = range(2, side - 3, 4)
        obstacles = np.array([[x, y, x + 2, y + 2] for x in corners for y in corners], dtype=np.float64)
        wall, cpu = [], []
        for _ in range(reps):
            start, start_cpu = time.perf_counter(), time.process_time()
            graph = VisibilityGraph.build(side, side, obstacles, RADIUS)
            wall.append(time.perf_counter() - start)
            cpu.append(time.process_time() - start_cpu)
        pairs = len(graph._vertex_class["block"])
        print(f"| {side}×{side} | {len(obstacles)} | {len(graph.vertices)} | {graph.blocks.grid.count:,} | {pairs:,} | "
              f"{1e3 * np.median(wall):.0f} | {1e3 * np.median(cpu):.0f} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default=str(Path(__file__).resolve().parents[1] / "scenarios/test_v1/test-016.json"))
    parser.add_argument("--reps", type=int, default=200)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--road-sides", type=int, nargs="*", default=[], help="road maps to time the build on")
    parser.add_argument("--build-reps", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    # Load the compiled kernels first, so that no timed call pays numba's cache load (or compile).
    warm_up()
    print(f"platform: {platform.platform()}; python {platform.python_version()}; "
          f"torch {torch.__version__}, {torch.get_num_threads()} thread(s); cpus {os.cpu_count()}")
    if args.road_sides:
        road_builds(args.road_sides, args.build_reps)

    if args.map == "synthetic":
        obstacles, width, height, name, scenario_goals = manhattan(), SIZE, SIZE, "synthetic Manhattan grid", None
    else:
        from sim.maps import load

        spec = load(args.map)
        obstacles, width, height, name = spec.obstacle_array(), spec.width, spec.height, Path(args.map).name
        scenario_goals = np.array([g.goal for g in spec.groups]) if hasattr(spec, "groups") else None
    start = time.perf_counter()
    graph = VisibilityGraph.build(width, height, obstacles, RADIUS)
    build_s = time.perf_counter() - start
    rng = np.random.default_rng(1)
    pool = rng.uniform(0, [width, height], (20000, 2))
    pool = pool[graph.is_free(pool)]
    goals = scenario_goals if scenario_goals is not None else pool[:8]
    start = time.perf_counter()
    graph.add_goals(goals)
    goals_s = time.perf_counter() - start
    t = graph._tensors
    print(f"map {name} {width}x{height}, {len(obstacles)} obstacle rectangles, radius {RADIUS}: {len(graph.vertices)} vertices, "
          f"{graph.blocks.grid.count} free blocks; entries {len(t['entry_xy'])}, "
          f"rect tests {len(t['test_rect'])}")

    rows = [("build (graph + block tables)", "-", f"{1e3 * build_s:.0f}", "-"),
            (f"add_goals ({len(goals)} goals)", "-", f"{1e3 * goals_s:.0f}", "-")]
    for n in (40, 240, 800, 2000):
        x = torch.as_tensor(pool[rng.integers(0, len(pool), n)])
        gid = torch.as_tensor(rng.integers(0, len(goals), n))
        for name, fn in (("sp", lambda: graph.sp(x, gid, V_MAX)), ("sd", lambda: graph.sd(x, gid))):
            ms = median_ms(fn, args.reps)
            rows.append((f"`{name}` batched", str(n), f"{ms:.3f}", f"{n / ms * 1e3:,.0f}"))
    n = 2000
    x, g = pool[rng.integers(0, len(pool), n)], goals[rng.integers(0, len(goals), n)]
    ms = median_ms(lambda: graph.distance(x, g), max(3, args.reps // 50))
    rows.append(("`distance` dense exact", str(n), f"{ms:.1f}", f"{n / ms * 1e3:,.0f}"))

    start = time.perf_counter()
    ref = Reference(obstacles, RADIUS, width, height)
    ref_build = time.perf_counter() - start
    rows.append(("reference build (shapely + networkx)", "-", f"{1e3 * ref_build:.0f}", "-"))
    n = 50
    start = time.perf_counter()
    got = np.array([ref.query(x[i], g[i]) for i in range(n)])
    ms = 1e3 * (time.perf_counter() - start)
    rows.append(("reference, one query at a time", str(n), f"{ms:.1f}", f"{n / ms * 1e3:,.0f}"))
    err = np.abs(got - graph.distance(x[:n], g[:n])).max()

    print("\n| what | agents | median ms per call | queries/s |\n|---|---:|---:|---:|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print(f"\nmax |SD - reference| on {n} pairs: {err:.2e}")


if __name__ == "__main__":
    main()
