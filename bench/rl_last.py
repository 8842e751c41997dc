"""An ES run's last θ (its checkpoint's, not the validation-selected one) as a model directory.

    OMP_NUM_THREADS=1 .venv/bin/python bench/rl_last.py runs/rl_timed --out runs/rl_timed/last

A run ships the checkpoint that validation selects (``RUN/model.safetensors``); this writes the
θ training ended with, so that it can be scored beside it on the same seeds. Its sidecar says
which iteration it is and that it was not selected. Nothing is chosen with it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from model import GRNN, ModelMeta, fill_parameters, load, save
from model.training.rl_files import load_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--selected-on", type=Path,
                        help="an evaluate --json on a validation set that selected this θ: its scores go in the sidecar")
    parser.add_argument("--label", help="the θ's policy label in --selected-on")
    args = parser.parse_args()
    state, config, architecture = load_checkpoint(args.run / "checkpoint")
    net = GRNN(architecture)
    fill_parameters(net, state.es.theta)
    _, shipped = load(args.run)
    t = state.es.iteration
    scores = next((v for v in state.validation if v["iteration"] == t), {})
    metrics = {**{k: scores[k] for k in ("R0", "Rinf") if k in scores}, "last_not_selected": 1.0}
    if args.selected_on:
        # Selected after all, on a larger validation (the evaluation named here): its means go in.
        summary = json.loads(args.selected_on.read_text())["policies"][args.label]
        metrics = {"R0": summary["R0"]["mean"], "Rinf": summary["Rinf"]["mean"], "R0_std": summary["R0"]["std"],
                   "Rinf_std": summary["Rinf"]["std"], "validated_at": t, "validation_episodes": summary["episodes"]}
    save(args.out, net, ModelMeta(radius=shipped.radius, v_max=shipped.v_max, dataset=shipped.dataset,
                                  method=shipped.method, iterations=t, rounds=t, metrics=metrics,
                                  config=config.to_dict()))
    print(f"{args.out}: iteration {t} of {args.run} (validation {json.dumps({k: scores.get(k) for k in ('R0', 'Rinf')})}; "
          f"the run ships iteration {state.best['iteration'] if state.best else None})")


if __name__ == "__main__":
    main()
