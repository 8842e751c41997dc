"""Spread over runs of a ``traffic-rules evaluate --json`` result: each run's mean over the scenarios.

``evaluate`` reports mean ± std over all scenarios × runs, which mostly measures how different the
maps are; this prints, per policy, the mean and std over runs k = 0..R-1 of the run's mean over
scenarios (finite episodes), the paper's "spread over the 10 runs".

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


if __name__ == "__main__":
    main()
