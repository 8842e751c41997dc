"""A training job's worker process, and a training run in this process as the CLI shows it.

``python -m server.worker OUT il|rl --scenarios DIR --validation DIR [--config JSON] [--resume]``
is what :class:`server.jobs.JobManager` starts, in its own session with stdout and stderr on
``OUT/log.txt``. ``--config`` holds the job's settings (``{"rounds": 2, "lr": 1e-4}``; see
:class:`~model.training.runs.ImitationRequest` / :class:`~model.training.runs.EvolutionRequest`).
It runs :mod:`model.training.runs` (the rules and the progress bar of ``traffic-rules
train-il|train-rl``) and then records its exit status in ``OUT/exit.json``: ``{"rc": 0}``
finished, 2 refused, 130 interrupted. A worker killed before that leaves no ``exit.json``, and
its job is judged by the process status alone.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from sim.files import atomic_write

EXIT_FILE = "exit.json"
EXIT_REFUSED, EXIT_INTERRUPTED = 2, 130  # the CLI's usage-error status; 128 + SIGINT


def run(request) -> int:
    """Train ``request`` (an ``ImitationRequest`` or ``EvolutionRequest``) here, with a progress bar.

    The bar and report lines go to stderr, the final summary to stdout, a refusal to stderr as
    ``error PATH: reason``. Returns the exit status: 0, :data:`EXIT_REFUSED` or :data:`EXIT_INTERRUPTED`.
    """
    from model.training import Bar, ImitationRequest, Interrupted, RunError, evolution, imitation

    train = imitation if isinstance(request, ImitationRequest) else evolution
    try:
        result = train(request, Bar())
    except RunError as err:
        print(f"error: {err}" if err.path is None else f"error {err}", file=sys.stderr)
        return EXIT_REFUSED
    except Interrupted as err:
        print(err, file=sys.stderr)
        return EXIT_INTERRUPTED
    if result.summary is not None:
        print(result.summary)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    from model.training import EvolutionRequest, ImitationRequest

    parser = argparse.ArgumentParser(prog="python -m server.worker", description="run one training job")
    parser.add_argument("out", help="the job's run directory")
    parser.add_argument("kind", choices=["il", "rl"])
    parser.add_argument("--scenarios", required=True, help="training scenario folder")
    parser.add_argument("--validation", required=True, help="validation scenario folder")
    parser.add_argument("--config", default="{}", help="JSON object of the job's settings")
    parser.add_argument("--resume", action="store_true", help="continue from the run's checkpoint")
    args = parser.parse_args(argv)
    kind = {"il": ImitationRequest, "rl": EvolutionRequest}[args.kind]
    request = kind(out=args.out, scenarios=args.scenarios, validation=args.validation, resume=args.resume,
                   **json.loads(args.config))
    rc = run(request)
    atomic_write(Path(args.out) / EXIT_FILE, json.dumps({"rc": rc}).encode())
    return rc


if __name__ == "__main__":
    sys.exit(main())
