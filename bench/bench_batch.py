"""One training batch, timed: 20 environments × 40 agents × 500 steps with a policy (a script).

Run: ``.venv/bin/python bench/bench_batch.py [--policy expert] [--scenarios test-000 test-005 test-016]
[--envs 20] [--reps 3] [--threads 1]``. Each batch is a full ``rollout`` — spawning, shortest
paths, the policy, the collision-free step, deletion and metrics — so the figure is what one
iteration of training pays per scenario. Prints machine info and a Markdown table with the median
over ``--reps`` and the split between navigator, policy and episode bookkeeping.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim import BaselinePolicy, ExpertPolicy, World, load, make_simulator, rollout  # noqa: E402


class Timed:
    """Wraps a callable and accumulates its wall time."""

    def __init__(self, fn):
        self.fn, self.seconds = fn, 0.0

    def __call__(self, *args):
        start = time.perf_counter()
        out = self.fn(*args)
        self.seconds += time.perf_counter() - start
        return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", choices=["expert", "baseline"], default="expert")
    parser.add_argument("--scenarios", nargs="+", default=["test-000", "test-005", "test-016"])
    parser.add_argument("--envs", type=int, default=20)
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"platform: {platform.platform()}; python {platform.python_version()}; torch {torch.__version__}, "
          f"{torch.get_num_threads()} thread(s)")
    print(f"command: python bench/bench_batch.py {' '.join(sys.argv[1:])}\n")
    print("| scenario | size | max agents | batch s (median) | navigator s | policy s | rest s |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for name in args.scenarios:
        spec = load(ROOT / "scenarios" / "test_v1" / f"{name}.json")
        world = World.for_scenario(spec)
        policy_cls = ExpertPolicy if args.policy == "expert" else BaselinePolicy
        runs = []
        for rep in range(args.reps):
            sim = make_simulator(world, spec)
            sim.step = Timed(sim.step)
            policy = Timed(policy_cls(world))
            start = time.perf_counter()
            result = rollout(world, spec, policy, seeds=list(range(args.envs)), simulator=sim)
            total = time.perf_counter() - start
            runs.append((total, sim.step.seconds, policy.seconds))
        total, nav, pol = (statistics.median(r[i] for r in runs) for i in range(3))
        print(f"| {name} | {spec.width}×{spec.height} | {spec.max_agents} | {total:.2f} | {nav:.2f} | {pol:.2f} | "
              f"{total - nav - pol:.2f} |")
        del result


if __name__ == "__main__":
    main()
