"""Paired differences of R_∞ between policies evaluated on the same scenarios and seeds.

    .venv/bin/python bench/paired.py docs/results/validation_fresh_seeds.json \
        docs/results/validation_fresh_seeds_it200.json --base rl_timed --base rl

Reads the per-episode metrics of one or more ``traffic-rules evaluate --json`` files (policies of
the later files are added beside those of the first; all must share scenarios and seeds) and
prints each policy's mean R_∞, its mean per family, and, against each ``--base``, the mean over
scenarios of the per-scenario difference with its standard error (the spread is between maps:
what a new map of the same kind may see) and how many scenarios are more than 0.05 below.
An episode without a finite R_∞ is counted and left out of its scenario's mean.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from pathlib import Path


def _per_scenario(files: list[Path]) -> tuple[dict[str, dict[str, float]], dict[str, str], int]:
    """{policy: {scenario: mean R_∞}}, {scenario: family}, episodes without a finite R_∞."""
    means, families, dropped = {}, {}, 0
    for path in files:
        data = json.loads(path.read_text())
        families |= data["scenario_families"]
        for policy, scenarios in data["per_scenario"].items():
            rows = {}
            for name, episodes in scenarios.items():
                values = [e["Rinf"] for e in episodes if e["Rinf"] is not None and math.isfinite(e["Rinf"])]
                dropped += len(episodes) - len(values)
                rows[name] = statistics.fmean(values) if values else math.nan
            means[policy] = rows
    names = {frozenset(rows) for rows in means.values()}
    if len(names) != 1:
        raise SystemExit("the files do not share their scenarios")
    return means, families, dropped


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+", type=Path)
    parser.add_argument("--base", action="append", default=[], help="policy to compare the others with")
    args = parser.parse_args()
    means, families, dropped = _per_scenario(args.results)
    names = sorted(next(iter(means.values())))
    print(f"{len(names)} scenarios; episodes without a finite R_inf, left out: {dropped}")
    kinds = sorted(set(families[n] for n in names))
    print("| policy | R_inf | " + " | ".join(kinds) + " |")
    for policy, rows in means.items():
        fam = [statistics.fmean(rows[n] for n in names if families[n] == k) for k in kinds]
        print(f"| {policy} | {statistics.fmean(rows[n] for n in names):.3f} | " + " | ".join(f"{x:.3f}" for x in fam) + " |")
    for base in args.base:
        for policy, rows in means.items():
            if policy == base:
                continue
            diff = [rows[n] - means[base][n] for n in names]
            se = statistics.stdev(diff) / math.sqrt(len(diff))
            worse = sum(d < -0.05 for d in diff)
            print(f"{policy} - {base}: {statistics.fmean(diff):+.3f} ± {se:.3f} (SE over maps); "
                  f"more than 0.05 below on {worse} of {len(diff)}")


if __name__ == "__main__":
    main()
