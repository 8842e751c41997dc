"""A timed rule with its clock stopped: the static model that answers as MODEL does at step S, forever.

    OMP_NUM_THREADS=1 .venv/bin/python bench/timed_freeze.py models/rl_timed --step 0 --out runs/rl_timed/frozen-0

The control for "does the phase matter": the RFU's first layer computes W_x·x + W_φ·φ(t) + b;
stopping the clock at S folds W_φ·φ(S) into the bias, which leaves a static net of the paper's
shape with the timed run's other weights. Evaluated beside MODEL on the same seeds, the
difference is what alternating over the cycle adds (not what the run's other weight changes
add). The script checks the frozen net's field equals MODEL's at step S on a test map.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from model import GRNN, GRNNConfig, LearnedPolicy, ModelMeta, heading_responses, load, save
from model.grnn import PHASE, phase
from sim import World
from sim import load as load_spec

CHECK_MAP = "scenarios/validation/validation-000-roads.json"


def freeze(net: GRNN, step: int) -> GRNN:
    """The static net equal to the timed ``net`` at ``step``."""
    if not net.config.timed:
        raise SystemExit("the model is static already: nothing to freeze")
    arch = {**net.config.to_dict()}
    del arch["period"]
    static = GRNN(GRNNConfig(**arch)).to(net.param_dtype())
    state = net.state_dict()
    w, b = state["rfu.layers.0.weight"], state["rfu.layers.0.bias"]
    state["rfu.layers.0.weight"] = w[:, :-PHASE].clone()
    state["rfu.layers.0.bias"] = b + w[:, -PHASE:] @ phase(step, net.config.period, w.dtype)
    static.load_state_dict(state)
    return static.eval()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--step", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    net, meta = load(args.model)
    static = freeze(net, args.step)
    spec = load_spec(CHECK_MAP)
    world = World.for_scenario(spec)
    a = heading_responses(world, LearnedPolicy(world, net), step=args.step)[1]
    b = heading_responses(world, LearnedPolicy(world, static))[1]
    gap = float((a - b).abs().max())
    assert gap < 1e-5, f"frozen field differs from the timed one at step {args.step} by {gap}"
    save(args.out, static, ModelMeta(radius=meta.radius, v_max=meta.v_max, dataset=meta.dataset,
                                     method=meta.method, iterations=meta.iterations, rounds=meta.rounds,
                                     metrics={"frozen_at_step": args.step}, config=meta.config))
    print(f"{args.out}: {args.model} frozen at step {args.step} (field equal to {gap:.1e} on {spec.name})")


if __name__ == "__main__":
    main()
