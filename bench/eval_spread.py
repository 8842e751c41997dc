"""Spread over runs of a ``traffic-rules evaluate --json`` result: each run's mean over the scenarios.

``evaluate`` reports mean ± std over all scenarios × runs, which mostly measures how different the
maps are; this prints, per policy, the mean and std over runs k = 0..R-1 of the run's mean over
scenarios, the paper's "spread over the 10 runs", for R_0 and R_∞ (scored episodes only), agents
delivered per 1,000 steps and the share of born agents stuck at the horizon (every episode); under
the table, as ``evaluate`` does, how many episodes were left out of the R means and where. With a
``baseline`` in the result, it also prints each policy's stuck agents over the set as a share of
the baseline's, pooled over all runs (issue #3 asks at most 0.25 of the expert) and per run (the
same share within run k).

    .venv/bin/python bench/eval_spread.py out/eval_table1.json
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from sim.evaluate import notes, summarise
from sim.metrics import SCORED, EpisodeMetrics

# (column, value of one episode); R only where the episode is scored, as in ``evaluate``.
COLUMNS: tuple[tuple[str, Callable[[EpisodeMetrics], float], int], ...] = (
    ("R_0", lambda m: m.R0 if m.status == SCORED else math.nan, 3),
    ("R_∞", lambda m: m.Rinf if m.status == SCORED else math.nan, 3),
    ("delivered / 1k steps", lambda m: m.delivered_per_1k, 1),
    ("stuck share", lambda m: m.stuck_share, 3),
)


def episodes(per_scenario: dict) -> dict[str, dict[str, list[EpisodeMetrics]]]:
    """The JSON's ``per_scenario`` back as metrics (``null`` R, as some writers store NaN, is NaN)."""
    return {policy: {name: [EpisodeMetrics(**{k: math.nan if v is None else v for k, v in run.items()})
                            for run in runs] for name, runs in scenarios.items()}
            for policy, scenarios in per_scenario.items()}


def per_run(scenarios: dict[str, list[EpisodeMetrics]], value: Callable[[EpisodeMetrics], float]) -> np.ndarray:
    """Each run's mean over the scenarios where ``value`` is defined (not NaN). Shapes: -> [runs]"""
    scores = np.array([[value(m) for m in runs] for runs in scenarios.values()], dtype=np.float64)  # [scenarios, runs]
    with warnings.catch_warnings():
        # A run with no scored episode has a NaN mean; the notes under the table say why.
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(scores, axis=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("result", type=Path, help="the --json output of traffic-rules evaluate")
    args = parser.parse_args()
    per_scenario = episodes(json.loads(args.result.read_text())["per_scenario"])
    print("| policy | " + " | ".join(f"{c} over runs" for c, _, _ in COLUMNS) + " |")
    print("|---|" + "---|" * len(COLUMNS))
    for policy, scenarios in per_scenario.items():
        cells = []
        for _, value, digits in COLUMNS:
            runs = per_run(scenarios, value)
            cells.append(f"{runs.mean():.{digits}f} ± {runs.std():.{digits}f}")
        print(f"| {policy} | " + " | ".join(cells) + " |")
    for line in notes({policy: summarise(scenarios) for policy, scenarios in per_scenario.items()}):
        print(line)
    if "baseline" in per_scenario:
        print_stuck_shares(per_scenario)


def stuck_per_run(scenarios: dict[str, list[EpisodeMetrics]]) -> np.ndarray:
    """Stuck agents over all scenarios, per run. Shapes: -> [runs]"""
    return np.array([[m.stuck for m in runs] for runs in scenarios.values()], dtype=np.float64).sum(0)


def print_stuck_shares(per_scenario: dict[str, dict[str, list[EpisodeMetrics]]]) -> None:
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
