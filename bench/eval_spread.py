"""Spread over runs of a ``traffic-rules evaluate --json`` result: each run's mean over the scenarios.

``evaluate`` reports mean ± std over all scenarios × runs, which mostly measures how different the
maps are; this prints, per policy, the mean and std over runs k = 0..R-1 of the run's mean over
scenarios (finite episodes), the paper's "spread over the 10 runs". With a ``baseline`` in the
result, it also prints each policy's stuck agents over the set as a share of the baseline's, pooled
over all runs (issue #3 asks at most 0.25 of the expert) and per run (the same share within run k).

    .venv/bin/python bench/eval_spread.py out/eval_table1.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("result", type=Path, help="the --json output of traffic-rules evaluate")
    args = parser.parse_args()
    per_scenario = json.loads(args.result.read_text())["per_scenario"]
    print("| policy | R_0 over runs | R_∞ over runs |\n|---|---|---|")
    for policy, scenarios in per_scenario.items():
        cells = []
        for key in ("R0", "Rinf"):
            scores = np.array([[run[key] if run[key] is not None else np.nan for run in runs]
                               for runs in scenarios.values()], dtype=np.float64)  # [scenarios, runs]
            scores[~np.isfinite(scores)] = np.nan
            per_run = np.nanmean(scores, axis=0)
            cells.append(f"{per_run.mean():.3f} ± {per_run.std():.3f}")
        print(f"| {policy} | {cells[0]} | {cells[1]} |")
    if "baseline" in per_scenario:
        print_stuck_shares(per_scenario)


def stuck_per_run(scenarios: dict) -> np.ndarray:
    """Stuck agents over all scenarios, per run. Shapes: -> [runs]"""
    return np.array([[run["stuck"] for run in runs] for runs in scenarios.values()], dtype=np.float64).sum(0)


def print_stuck_shares(per_scenario: dict) -> None:
    base = stuck_per_run(per_scenario["baseline"])
    print("\n| policy | stuck / baseline's, pooled | per run: median (min–max) |\n|---|---|---|")
    for policy, scenarios in per_scenario.items():
        if policy == "baseline":
            continue
        own = stuck_per_run(scenarios)
        share = own / base
        print(f"| {policy} | {own.sum() / base.sum():.3f} | {np.median(share):.3f} ({share.min():.3f}–{share.max():.3f}) |")


if __name__ == "__main__":
    main()
