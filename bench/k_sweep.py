"""Choose K (the GRNN's recurrent iterations) on the validation set, never on the test set.

For each K the net is fitted with Adam to the expert ``π*`` on states the expert visits on
training maps, and scored by the same loss, ``mean |π_θ − π*|² / v_max²``, on states the
expert visits on validation maps (DESIGN §6 Gap: K is not given). Every K sees the same
states, the same minibatches and the same initial seed, so the differences come from K alone;
``--seeds`` repeats the fit with other seeds to show its noise.

    .venv/bin/python bench/k_sweep.py --json docs/results/k_sweep.json

Defaults: 24 training maps of ``scenarios/il_train``, 12 of ``scenarios/validation`` (both
spread over their families and sizes, ``model.training.scenarios.spread``), the first 300 steps of one expert episode each, every 10th step
recorded; 600 Adam steps at lr 1e-3 (the first DAgger round's rate), batches of 1024 states
over 4 maps; K in 1, 2, 4, 6, 8, 12, 16.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch

from model import GRNN, GRNNConfig
from model.training.demos import DemoSet, collect
from model.training.imitation import DaggerConfig, dataset_loss, fit, initial_state
from model.training.scenarios import spread
from sim import load

ROOT = Path(__file__).resolve().parents[1]


def _picked(folder: Path, count: int) -> list[Path]:
    """``count`` scenario files of ``folder``, spread over its families and sizes."""
    files = sorted(folder.glob("*.json"))
    by_name = {load(f).name: f for f in files}
    return [by_name[s.name] for s in spread([load(f) for f in files], count)]


def demonstrations(paths: list[Path], horizon: int, every: int, seed: int) -> DemoSet:
    """The expert's visited states on each scenario, labelled by the expert."""
    data = DemoSet(capacity=10**7)
    generator = torch.Generator().manual_seed(seed)
    for path in paths:
        spec = load(path)
        samples, _, _ = collect(spec, lambda world, expert: expert, [seed], every, min(horizon, spec.horizon))
        data.add(data.map_index(spec), samples, generator)
    return data


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", default="scenarios/il_train")
    parser.add_argument("--validation", default="scenarios/validation")
    parser.add_argument("--train-maps", type=int, default=24)
    parser.add_argument("--validation-maps", type=int, default=12)
    parser.add_argument("--horizon", type=int, default=300, help="steps of each expert episode")
    parser.add_argument("--every", type=int, default=10, help="record every n-th step")
    parser.add_argument("--steps", type=int, default=600, help="Adam steps per fit")
    parser.add_argument("--ks", default="1,2,4,6,8,12,16")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds of the fit")
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args(argv)
    if "test" in Path(args.validation).name:
        print(f"error {args.validation}: K is chosen on the validation set, never on a test set", file=sys.stderr)
        return 2
    torch.set_num_threads(1)

    train_paths = _picked(ROOT / args.train, args.train_maps)
    val_paths = _picked(ROOT / args.validation, args.validation_maps)
    start = time.perf_counter()
    train = demonstrations(train_paths, args.horizon, args.every, seed=0)
    val = demonstrations(val_paths, args.horizon, args.every, seed=1)
    v_max = load(train_paths[0]).agent.v_max
    print(f"{len(train)} training states on {len(train_paths)} maps, {len(val)} validation states on "
          f"{len(val_paths)} maps ({time.perf_counter() - start:.0f} s)", file=sys.stderr)

    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    for k in (int(v) for v in args.ks.split(",")):
        losses, fit_s = [], []
        for seed in seeds:
            config = DaggerConfig(iterations=args.steps, lr=1e-3, first_round_lr=None, seed=seed)
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(seed)
                net = GRNN(GRNNConfig(k=k))
            state = initial_state(config, net)
            state.data = train
            t0 = time.perf_counter()
            fit(state, config, v_max, round_index=1)
            fit_s.append(time.perf_counter() - t0)
            losses.append(dataset_loss(state.net, val, v_max))
        row = {"k": k, "validation_loss": losses, "median": statistics.median(losses), "fit_s": fit_s}
        rows.append(row)
        print(f"K={k:<3} validation loss {row['median']:.4f} (seeds {seeds}: "
              f"{', '.join(f'{v:.4f}' for v in losses)})  fit {statistics.median(fit_s):.0f} s", file=sys.stderr)
    best = min(rows, key=lambda r: r["median"])
    result = {"train": [p.relative_to(ROOT).as_posix() for p in train_paths],
              "validation": [p.relative_to(ROOT).as_posix() for p in val_paths],
              "train_states": len(train), "validation_states": len(val),
              "settings": {k: v for k, v in vars(args).items() if k != "json"}, "rows": rows, "best_k": best["k"]}
    print(json.dumps({"best_k": best["k"], "median_loss": {r["k"]: round(r["median"], 4) for r in rows}}))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
