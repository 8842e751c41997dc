"""Per-family validation R_∞ of an ES run's validations against its guard (``train-rl --guard``).

Reads ``RUN/history.json`` and prints, for each validation, the mean R_∞, each family's mean
minus the guard's on the same episodes, the families behind by more than 0.02 and whether the
validation passes the guard; then the run's selection. With several runs (validated on the same
episodes: same set, count, runs and seed), the guard's row must agree between them.

    .venv/bin/python bench/guard_table.py runs/rl_timed3 runs/rl_timed3w --json docs/results/guard_round3.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from model.training.selection import FAMILY_MARGIN, behind, family_means


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--json", type=Path, help="also write the table here")
    args = parser.parse_args()
    out, guard_means = {}, None
    for run in args.runs:
        record = json.loads((run / "history.json").read_text())
        guard = record["reference"]["guard"]["per_scenario"]
        g = family_means(guard, guard)
        if guard_means is not None and g != guard_means:
            raise SystemExit(f"{run}: its guard scores differ from the first run's; not the same episodes")
        guard_means = g
        if out == {}:
            print(f"guard {record['reference']['guard']['model']}: R_inf {record['reference']['guard']['Rinf']:.3f}; "
                  + ", ".join(f"{f} {v:.3f}" for f, v in g.items()))
            print("| run | iteration | R_inf | " + " | ".join(g) + " | behind |")
        rows = []
        for v in record["validation"]:
            mine = family_means(v["per_scenario"], guard)
            late = behind(v["per_scenario"], guard)
            rows.append({"iteration": v["iteration"], "Rinf": v["Rinf"],
                         "minus_guard": {f: mine[f] - g[f] for f in g}, "behind": late})
            print(f"| {run.name} | {v['iteration']} | {v['Rinf']:.3f} | "
                  + " | ".join(f"{mine[f] - g[f]:+.3f}" for f in g) + f" | {', '.join(late) or '–'} |")
        out[str(run)] = {"validations": rows, "best": record.get("best"),
                         "iterations_done": len(record.get("iterations", []))}
        best = record.get("best") or {}
        print(f"  selected: iteration {best.get('iteration')} ({best.get('reason')})")
    if args.json:
        args.json.write_text(json.dumps({"margin": FAMILY_MARGIN, "guard_family_means": guard_means, "runs": out},
                                        indent=1) + "\n")


if __name__ == "__main__":
    main()
