"""One junction's timed rule over a cycle (issue #17): how much of each heading's move it lets through.

    OMP_NUM_THREADS=1 .venv/bin/python bench/timed_junction.py runs/rl_timed/last \
        --scenario scenarios/validation/validation-005-roads.json \
        --out docs/img/timed_junction.png --json docs/results/timed_junction.json

For every free block with four free neighbours (a junction: on two-block roads a block beside a
wall has three, one where two roads cross has four) the rule is read as a
field at each step of one cycle (``model.heading_responses(world, policy, step=t)``, headings E,
N, W, S at the block centre). "Let through" is the rule's velocity along the heading over v_max:
1 passes the move unchanged, 0 stops it, below 0 turns it back. The junction drawn is the one
whose let-through varies most over the cycle (sum over headings of max − min), so the picture
shows the rule's signal where it has one; the JSON keeps every junction's variation, so a rule
that barely changes anywhere says so too. A static rule (no period) is drawn flat at t = 0..59.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from _machine import machine_info
from model import HEADINGS, LearnedPolicy, heading_responses, load
from sim import Scenario
from sim import load as load_spec
from sim.world import World

NAMES = ("E", "N", "W", "S")


def let_through(world: World, policy: LearnedPolicy, steps: range) -> np.ndarray:
    """Let-through per step, block and heading.

    Shapes: -> [T, B, 4] float64
    """
    rows = []
    for t in steps:
        _, v = heading_responses(world, policy, step=t)  # [B, 4, 2]
        rows.append((v * HEADINGS).sum(-1) / world.v_max)
    return torch.stack(rows).numpy()


def draw(world: World, block: int, curves: np.ndarray, steps: range, title: str, out: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    fig = Figure(figsize=(10, 4))
    FigureCanvasAgg(fig)
    ax_map, ax = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for (x0, y0, x1, y1) in world.spec.obstacles:
        ax_map.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="0.35"))
    cx, cy = world.grid.centres[block]
    ax_map.add_patch(Rectangle((cx - 0.5, cy - 0.5), 1, 1, color="tab:red"))
    ax_map.set_xlim(0, world.spec.width)
    ax_map.set_ylim(0, world.spec.height)
    ax_map.set_aspect("equal")
    ax_map.set_title(f"{world.spec.name}: block ({cx:.1f}, {cy:.1f})")
    for k, name in enumerate(NAMES):
        ax.plot(list(steps), curves[:, k], label=f"heading {name}")
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel("step t (one cycle)")
    ax.set_ylabel("let through: v · heading / v_max")
    ax.set_ylim(-1.05, 1.05)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", help="model directory (timed or static)")
    parser.add_argument("--scenario", required=True, help="map or scenario file")
    parser.add_argument("--out", type=Path, required=True, help="PNG to write")
    parser.add_argument("--json", type=Path, help="curves and every junction's variation")
    args = parser.parse_args()
    net, _ = load(args.model)
    spec = load_spec(args.scenario)
    world = World.for_scenario(spec) if isinstance(spec, Scenario) else World.build(spec)
    policy = LearnedPolicy(world, net)
    period = net.config.period
    steps = range(period or 60)
    field = let_through(world, policy, steps)  # [T, B, 4]
    degree = (world.grid.neighbours >= 0).sum(1)
    junctions = np.flatnonzero(degree == 4)
    variation = (field.max(0) - field.min(0)).sum(-1)  # [B]
    block = int(junctions[np.argmax(variation[junctions])])
    title = f"{args.model}, period {period} steps" if period else f"{args.model} (static)"
    draw(world, block, field[:, block, :], steps, title, args.out)
    print(f"junction {block} at {world.grid.centres[block].tolist()}: variation {variation[block]:.3f} "
          f"(median over {len(junctions)} junctions {float(np.median(variation[junctions])):.3f})")
    if args.json:
        args.json.write_text(json.dumps({
            "command": f"OMP_NUM_THREADS=1 .venv/bin/python bench/timed_junction.py {args.model} --scenario "
                       f"{args.scenario} --out {args.out} --json {args.json}",
            "machine": machine_info(), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "model": args.model, "period": period, "scenario": spec.name, "block": block,
            "centre": world.grid.centres[block].tolist(), "headings": list(NAMES),
            "let_through": field[:, block, :].round(4).tolist(),
            "junction_variation": {"count": int(len(junctions)), "max": float(variation[junctions].max()),
                                   "median": float(np.median(variation[junctions])),
                                   "mean": float(variation[junctions].mean())},
        }, indent=1) + "\n")


if __name__ == "__main__":
    main()
