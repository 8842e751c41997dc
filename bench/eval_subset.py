"""Rows of an evaluation for a subset of its scenarios: e.g. the large maps of the test set.

    .venv/bin/python bench/eval_subset.py docs/results/families_before.json --scenarios scenarios/test --min-side 48

Reads the per-episode metrics that ``traffic-rules evaluate --json`` keeps and the scenario
files (for their sizes), and prints, per policy, the means over the subset's episodes: R_0 and
R_∞ over scored episodes (with how many were), delivered per 1,000 steps and the stuck share
over all of them (the definitions of ``sim.metrics.EpisodeMetrics``). The spread is over runs:
run k is the k-th seed of every kept scenario, and ``±`` is the standard deviation of the
per-run means of R_∞ and delivered (how much the row moves with the seeds, not between maps).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim import load  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("result", help="JSON written by traffic-rules evaluate --json")
    parser.add_argument("--scenarios", required=True, help="the folder the evaluation ran on")
    parser.add_argument("--min-side", type=int, default=0, help="keep maps whose longer side is at least this")
    parser.add_argument("--min-agents", type=int, default=0, help="keep scenarios with at least this max_agents")
    args = parser.parse_args(argv)
    result = json.loads(Path(args.result).read_text())
    specs = {s.name: s for s in map(load, sorted(Path(args.scenarios).glob("*.json")))}
    keep = [n for n in result["scenarios"]
            if max(specs[n].width, specs[n].height) >= args.min_side and specs[n].max_agents >= args.min_agents]
    print(f"{len(keep)} of {len(result['scenarios'])} scenarios (longer side ≥ {args.min_side}, "
          f"max_agents ≥ {args.min_agents}): {', '.join(keep)}")
    print("| policy | R_0 | R_∞ (± over runs) | delivered / 1k steps (± over runs) | stuck share | scored episodes |\n"
          "|---|---|---|---|---|---|")
    mean = (lambda v: statistics.fmean(v) if v else math.nan)
    spread = (lambda v: statistics.stdev(v) if len(v) > 1 else math.nan)
    per_1k = (lambda m: m["delivered"] / m["steps"] * 1000)
    for policy, per in result["per_scenario"].items():
        episodes = [m for n in keep for m in per[n]]
        scored = [m for m in episodes if _scored(m)]
        runs = range(min(len(per[n]) for n in keep))
        run_rinf = [mean([per[n][k]["Rinf"] for n in keep if _scored(per[n][k])]) for k in runs]
        run_delivered = [mean([per_1k(per[n][k]) for n in keep]) for k in runs]
        print(f"| {policy} | {mean([m['R0'] for m in scored]):.3f} | {mean([m['Rinf'] for m in scored]):.3f} "
              f"± {spread(run_rinf):.3f} | {mean([per_1k(m) for m in episodes]):.1f} ± {spread(run_delivered):.1f} "
              f"| {mean([m['stuck'] / m['born'] if m['born'] else 0.0 for m in episodes]):.3f} "
              f"| {len(scored)} of {len(episodes)} |")
    return 0


def _scored(m: dict) -> bool:
    return math.isfinite(m["R0"]) and math.isfinite(m["Rinf"])


if __name__ == "__main__":
    sys.exit(main())
