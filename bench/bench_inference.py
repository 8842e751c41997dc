"""Per-step inference cost: our environment-centric policy against an agent-centric GNN (Fig. FPS).

Run: ``.venv/bin/python bench/bench_inference.py [--map scenarios/test_v1/test-016.json] [--threads 1]``.

On one map, for each agent count, agents stand at random free positions (clear of obstacles by
the agent radius; agents may overlap each other, which does not change the cost) with the
scenario's group goals, and one step of inference is timed, side by side in one run:

- ours (:class:`model.policy.LearnedPolicy`): ``SP`` + block lookup + RFU + clamp, and apart
  ``SP`` alone and the RFU alone (``GRNN.query`` on prepared inputs). The GRNN recurrence
  (``hidden_states``) runs once per map and is reported on its own line.
- the peer (:class:`bench.agent_gnn.AgentGNNPolicy`): ``SP`` + radius graph + observations +
  encoder + message rounds + decoder + clamp, and apart the graph construction alone.

Both nets have random weights (the cost does not depend on them). The repetitions of all timed
calls are interleaved, so machine noise hits every column alike; each figure is a median.
Prints machine info, the command and a Markdown table; saves a log-log plot.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.agent_gnn import AgentGNN, AgentGNNConfig, AgentGNNPolicy, radius_graph  # noqa: E402
from model.grnn import GRNN, GRNNConfig, parameter_count  # noqa: E402
from model.policy import LearnedPolicy  # noqa: E402
from sim import World, load  # noqa: E402
from _machine import machine_info  # noqa: E402

AGENTS = (10, 40, 120, 240, 1000, 4000)
PAPER_MS_AT_240 = 400.0  # paper Fig. FPS, §V


def machine() -> str:
    return machine_info()


def free_positions(world: World, n: int, rng: np.random.Generator) -> torch.Tensor:
    """``n`` uniform points clear of obstacles by the agent radius (rejection sampling).

    Shapes: -> [n, 2] float64
    """
    spec, out, have = world.spec, [], 0
    while have < n:
        p = rng.uniform((0.0, 0.0), (spec.width, spec.height), size=(4 * n + 64, 2))
        p = p[world.graph.is_free(p)]
        out.append(p)
        have += len(p)
    return torch.from_numpy(np.concatenate(out)[:n])


def median_ms(calls: dict[str, callable], min_reps: int, max_reps: int, budget_s: float) -> dict[str, float]:
    """Median wall time of each call in ms, repetitions interleaved across the calls."""
    for f in calls.values():  # warm-up
        f(), f()
    times = {name: [] for name in calls}
    start = time.perf_counter()
    reps = 0
    while reps < min_reps or (reps < max_reps and time.perf_counter() - start < budget_s):
        for name, f in calls.items():
            t = time.perf_counter()
            f()
            times[name].append(time.perf_counter() - t)
        reps += 1
    return {name: 1e3 * float(np.median(t)) for name, t in times.items()} | {"reps": reps}


def plot(rows: list[dict], hidden_ms: float, path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r["agents"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.loglog(n, [r["gnn"] for r in rows], "o-", color="tab:red", label="agent-centric GNN, per step")
    ax.loglog(n, [r["gnn_graph"] for r in rows], "o:", color="tab:red", alpha=0.6,
              label="  of which radius graph")
    ax.loglog(n, [r["ours"] for r in rows], "s-", color="tab:blue", label="ours (SP + lookup + RFU), per step")
    ax.loglog(n, [r["sp"] for r in rows], "s:", color="tab:blue", alpha=0.6, label="  of which SP")
    ax.loglog(n, [r["rfu"] for r in rows], "s--", color="tab:blue", alpha=0.6, label="  of which RFU")
    ax.axhline(hidden_ms, color="tab:gray", ls="--", lw=1, label=f"ours, GRNN once per map ({hidden_ms:.1f} ms)")
    ax.plot([240], [PAPER_MS_AT_240], "*", color="k", ms=10, label="paper Fig. FPS: 400 ms at 240")
    ax.set_xlabel("agents")
    ax.set_ylabel("ms per step (median)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="scenarios/test_v1/test-016.json", help="scenario (its goals are used)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--agents", type=int, nargs="+", default=list(AGENTS))
    parser.add_argument("--budget", type=float, default=2.0, help="seconds of repetitions per agent count")
    parser.add_argument("--plot", default="docs/img/inference_cost.png")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="write the rows, the machine and the command here")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    print(f"machine: {machine()}")
    print(f"command: {' '.join([Path(sys.executable).name] + sys.argv)}")

    spec = load(ROOT / args.map)
    world = World.for_scenario(spec)
    grnn, peer_net = GRNN(GRNNConfig()).eval(), AgentGNN(AgentGNNConfig()).eval()
    c, g = peer_net.config, grnn.config
    print(f"map: {spec.name} ({spec.width}×{spec.height}, {world.grid.count} free blocks, "
          f"{len(world.goals)} goals, r {world.radius}, v_max {world.v_max})")
    print(f"ours: GRNN K={g.k}, aggregate {g.aggregate}, |h|={g.hidden}; {parameter_count(grnn):,} parameters")
    print(f"peer: agent-centric GNN, encoder {4 + c.patch ** 2}→{c.hidden}→{c.hidden} (goal offset, v̄, "
          f"{c.patch}×{c.patch} occupancy), {c.rounds} message rounds (M: {c.hidden + 2}→{c.hidden}→{c.hidden}, "
          f"mean; U: {2 * c.hidden}→{c.hidden}), decoder {c.hidden}→{c.hidden}→2; radius graph "
          f"{c.radius} blocks, ≤{c.max_neighbours} nearest, dense cdist ≤{c.dense_limit} agents else uniform grid; "
          f"{parameter_count(peer_net):,} parameters")

    hidden_times = []
    with torch.inference_mode():
        for _ in range(20):
            t = time.perf_counter()
            grnn.hidden_states(world.grid)
            hidden_times.append(time.perf_counter() - t)
    hidden_ms = 1e3 * float(np.median(hidden_times))
    ours, peer = LearnedPolicy(world, grnn), AgentGNNPolicy(world, peer_net)

    rows = []
    for n in args.agents:
        x = free_positions(world, n, rng)
        gid = torch.as_tensor(rng.integers(0, len(world.goals), size=n))
        with torch.inference_mode():
            v_bar = world.graph.sp(x, gid, world.v_max)
            block, offsets = world.grid.locate(x)
            offsets = offsets.float()
            v_bar32 = v_bar.float()
            x32 = x.float()
            degree = float((peer.graph(x) >= 0).sum(1).float().mean()) if n > 1 else 0.0

        def rfu():
            with torch.inference_mode():
                grnn.query(ours.hidden, block, offsets, v_bar32, v_max=world.v_max)

        def sp():
            with torch.inference_mode():
                world.graph.sp(x, gid, world.v_max)

        def graph():
            with torch.inference_mode():
                peer.graph(x)

        calls = {"ours": lambda: ours(x, gid), "sp": sp, "rfu": rfu, "gnn": lambda: peer(x, gid), "gnn_graph": graph}
        if n > c.dense_limit:  # the dense builder too, to show the switch is not a handicap
            def dense():
                with torch.inference_mode():
                    radius_graph(x32, c.radius, c.max_neighbours, dense_limit=n)
            calls["dense_graph"] = dense
        row = median_ms(calls, min_reps=30, max_reps=2000, budget_s=args.budget)
        row |= {"agents": n, "degree": degree}
        rows.append(row)
        print(f"  {n} agents: {row['reps']} reps, ours {row['ours']:.3f} ms, gnn {row['gnn']:.3f} ms", flush=True)

    print(f"\nours, once per map: GRNN hidden_states ({world.grid.count} blocks, K={g.k}) "
          f"{hidden_ms:.2f} ms (median of {len(hidden_times)})")
    print("\n| agents | ours ms | of which SP ms | RFU ms | agent-GNN ms | of which graph ms | mean degree "
          "| GNN / ours | nets only: (GNN − SP) / (ours − SP) |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['agents']:,} | {r['ours']:.3f} | {r['sp']:.3f} | {r['rfu']:.3f} | {r['gnn']:.3f} "
              f"| {r['gnn_graph']:.3f} | {r['degree']:.1f} | {r['gnn'] / r['ours']:.1f}× "
              f"| {(r['gnn'] - r['sp']) / (r['ours'] - r['sp']):.1f}× |")
    for r in rows:
        if "dense_graph" in r:
            print(f"\n{r['agents']:,} agents: uniform-grid graph {r['gnn_graph']:.3f} ms, dense cdist graph "
                  f"{r['dense_graph']:.3f} ms (same neighbours); with the dense graph the GNN step would be "
                  f"{r['gnn'] - r['gnn_graph'] + r['dense_graph']:.3f} ms.", end="")
    print("\n\nSP is the same call in both columns; 'nets only' subtracts its median from both (a derived "
          "figure, not a separate timing).")
    at240 = next((r for r in rows if r["agents"] == 240), None)
    if at240:
        ratio = at240["gnn"] / at240["ours"]
        print(f"\ntargets at 240 agents: ours {at240['ours']:.3f} ms (< 3 ms: "
              f"{'met' if at240['ours'] < 3 else 'NOT met'}); GNN / ours {ratio:.1f}× "
              f"(≥ 10×: {'met' if ratio >= 10 else 'NOT met'}); paper: {PAPER_MS_AT_240:.0f} ms")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "machine": machine(), "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "command": " ".join([Path(sys.executable).name] + sys.argv), "map": spec.name,
            "threads": torch.get_num_threads(), "hidden_states_ms": hidden_ms, "rows": rows}, indent=1) + "\n")
    path = ROOT / args.plot
    plot(rows, hidden_ms, path, f"{spec.name}, {torch.get_num_threads()} thread(s), median ms per step")
    print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
