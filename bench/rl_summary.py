"""Training throughput and convergence of an ES run directory (``traffic-rules train-rl --out DIR``).

Reads ``DIR/history.json`` (written every checkpoint) and prints the iterations done, the wall
time spent in iterations, environment-steps and agent-slot-steps per second, and the validation
scores beside the baseline's and (reference only) the expert's.

    .venv/bin/python bench/rl_summary.py models/rl
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from _machine import machine_info


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    args = parser.parse_args()
    record = json.loads((args.run / "history.json").read_text())
    config, its = record["config"], record["iterations"]
    population = config["es"]["population"]
    horizon = config["horizon"] or 500  # every shipped scenario has T = 500
    slots = 40  # max_agents of every shipped scenario
    wall = [it["wall_s"] for it in its]
    total = sum(wall)
    print(f"machine: {machine_info()}")
    print(f"iterations: {len(its)}; time in iterations: {total / 60:.1f} min; "
          f"median {statistics.median(wall):.2f} s per iteration (B = {population}, T = {horizon})")
    print(f"environment-steps/s: {population * horizon * len(its) / total:,.0f}; "
          f"agent-slot-steps/s: {population * horizon * slots * len(its) / total:,.0f}")
    ref = record["reference"]
    print("validation (first 4 il_train_v1 scenarios x 2 seeds):")
    for name in ("baseline", "expert"):
        if name in ref:
            print(f"  {name:<9} R_0 {ref[name]['R0']:.3f}  R_inf {ref[name]['Rinf']:.3f}  stuck {ref[name]['stuck']:.1f}")
    for v in record["validation"]:
        print(f"  it {v['iteration']:>5} R_0 {v['R0']:.3f}  R_inf {v['Rinf']:.3f}  stuck {v['stuck']:.1f}")


if __name__ == "__main__":
    main()
