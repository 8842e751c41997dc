"""Training commands: ``train-il`` (DAgger), ``train-rl`` (evolution strategies) and ``blend``
(a rule between two trained ones).

Each builds a request of :mod:`model.training.runs` from its flags and runs it in this process
with :func:`server.worker.run`, which the service's job worker runs too: one set of rules for
starting and resuming a run, one progress bar, one set of messages. Flags left out are left to
the request's defaults (the scenario folders, ``--validation-count`` 6 for IL and 14 for RL, one
thread, ``--init pass-through``, the in-process backend).
"""

from __future__ import annotations

import argparse
from dataclasses import fields
from pathlib import Path

from server.cli.common import positive


def _request(kind, args: argparse.Namespace):
    """The request of type ``kind`` holding every flag the user gave."""
    given = {f.name: getattr(args, f.name) for f in fields(kind) if getattr(args, f.name, None) is not None}
    return kind(**given)


def cmd_train_il(args: argparse.Namespace) -> int:
    from model.training import ImitationRequest
    from server.worker import run

    return run(_request(ImitationRequest, args))


def cmd_train_rl(args: argparse.Namespace) -> int:
    from model.training import EvolutionRequest
    from server.worker import run

    return run(_request(EvolutionRequest, args))


def cmd_blend(args: argparse.Namespace) -> int:
    import sys

    from model.training.blend import blend
    from model.weights import SIDECAR_FILE, save
    from server.cli.common import EXIT_INVALID

    out = Path(args.out)
    if (out / SIDECAR_FILE).exists():  # never overwrite a model someone saved
        print(f"{out}: holds a model already; choose another --out", file=sys.stderr)
        return EXIT_INVALID
    try:
        net, meta = blend(args.start, args.end, args.weight)
    except ValueError as err:  # WeightsError is one: it names the file
        print(f"blend: {err}", file=sys.stderr)
        return EXIT_INVALID
    save(out, net, meta)
    print(f"wrote {out}: (1 - {args.weight}) x {args.start} + {args.weight} x {args.end} ({meta.method})")
    return 0


def _run_directory(p, validation_help: str) -> None:
    """The flags every training command starts with: where the run lives and what it sees."""
    p.add_argument("--out", required=True, help="run directory: weights, checkpoint, history, plot")
    p.add_argument("--scenarios", help="training scenario folder")
    p.add_argument("--validation", help=validation_help)
    p.add_argument("--validation-count", type=positive, help="N validation scenarios, spread over families and sizes")


def _seed_and_threads(p) -> None:
    p.add_argument("--seed", type=int, help="seed of the run (default 0)")
    p.add_argument("--threads", type=positive, help="torch CPU threads (default 1)")


def add_parsers(sub) -> None:
    p = sub.add_parser("train-il", help="imitation learning (DAgger) of the GRNN from the road-rule expert")
    _run_directory(p, "held-out validation scenario folder")
    p.add_argument("--rounds", type=positive, help="DAgger rounds (default 20; may be raised on --resume)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    p.add_argument("--scenarios-per-round", type=positive, help="training scenarios per round (default 24)")
    p.add_argument("--iterations", type=positive, help="Adam steps per round (default 1000)")
    p.add_argument("--runs-per-scenario", type=positive, help="seeded environments per scenario (default 2)")
    p.add_argument("--horizon", type=positive, help="steps per rollout (default: the scenario's)")
    p.add_argument("--lr", type=float, help="Adam learning rate after round 0 (default 1e-4)")
    _seed_and_threads(p)
    p.set_defaults(run=cmd_train_il)

    p = sub.add_parser("train-rl", help="reinforcement learning (evolution strategies) of the GRNN, no expert")
    _run_directory(p, "held-out validation folder (apart from the training and the test set)")
    p.add_argument("--iterations", type=positive, help="ES iterations (default 3000; may be raised on --resume)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    p.add_argument("--population", type=positive, help="perturbations per iteration, even (default 20)")
    p.add_argument("--scenarios-per-iteration", type=positive,
                   help="training scenarios a candidate's fitness averages over, drawn across families and the "
                        "size curriculum's buckets (default 4)")
    p.add_argument("--lr", type=float, help="ES step size η until 4/5 of the iterations, then 2e-5 (default: the paper's 2e-4)")
    p.add_argument("--init",
                   help="'pass-through' (RFU fitted to return v̄, default), 'random', or a model directory: "
                        "an earlier ES run's weights (e.g. models/rl) stay pure RL; weights an expert taught "
                        "(IL, or ES from IL) make the labelled rl-es-from-il variant")
    p.add_argument("--horizon", type=positive, help="steps per rollout (default: the scenario's)")
    p.add_argument("--validation-runs", type=positive,
                   help="seeds per validation scenario (default 2); the shipped checkpoint is selected on "
                        "validation-count × validation-runs episodes")
    p.add_argument("--curriculum", choices=["staged", "all"],
                   help="staged: small maps first, then medium, then all sizes (default); all: every size from "
                        "iteration 0 (for a run started from a trained rule)")
    p.add_argument("--period", type=positive,
                   help="train a timed rule whose phase input cycles every PERIOD steps (DESIGN §12); with "
                        "--init a static model, iteration 0 answers exactly as that model")
    p.add_argument("--guard", metavar="MODEL",
                   help="the rule this run is to replace (e.g. models/rl): the shipped checkpoint is one whose "
                        "validation R_∞ is at most 0.02 below this model's in every family, where one is")
    p.add_argument("--guard-weight", type=float, metavar="LAMBDA",
                   help="with --guard: roll the guard out on every training scenario too, and count a scenario "
                        "where the candidates are behind it 1 + LAMBDA times in the fitness (default 0: off)")
    p.add_argument("--backend", choices=["inprocess", "ray"],
                   help="where the population is simulated (ray: pip install 'traffic-rules[ray]')")
    p.add_argument("--workers", type=positive, help="Ray workers (--backend ray)")
    _seed_and_threads(p)
    p.set_defaults(run=cmd_train_rl)

    p = sub.add_parser("blend", help="a rule between two: (1 - W) x FROM + W x TO in weight space (a static FROM "
                                     "of a timed TO gains zero phase weights)")
    p.add_argument("start", metavar="FROM", help="model directory at W = 0 (e.g. models/rl)")
    p.add_argument("end", metavar="TO", help="model directory at W = 1 (e.g. models/rl_timed)")
    p.add_argument("--weight", type=float, required=True, help="W in [0, 1]")
    p.add_argument("--out", required=True, help="model directory to write (must not hold a model)")
    p.set_defaults(run=cmd_blend)
