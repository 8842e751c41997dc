"""Simulation commands: ``simulate`` (one scenario, seeded runs), ``evaluate`` (Table I over a set)
and ``choose`` (a site trial: per map, the candidate rule that did best there, :mod:`sim.trial`)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from server.cli.common import EXIT_INVALID, json_files, policy, positive, scenario_or_exit


def _fmt_stat(values) -> str:
    import numpy as np

    a = np.asarray(values, dtype=np.float64)
    a = a[~np.isnan(a)]  # unscored runs are NaN; with none left there is no mean to show
    return f"{a.mean():.3f} ± {a.std():.3f}" if len(a) else "nan ± nan"


def cmd_simulate(args: argparse.Namespace) -> int:
    import time

    import numpy as np

    from sim.episode import EpisodeConfig, rollout
    from sim.world import World

    spec = scenario_or_exit(args.scenario)
    name, factory = policy(args.policy)
    world = World.for_scenario(spec)
    start = time.perf_counter()
    if args.movie:
        from server.movie import FORMATS

        if Path(args.movie).suffix.lower() not in FORMATS:  # before the simulation, not after it
            print(f"error {args.movie}: a movie is .gif or .mp4", file=sys.stderr)
            return EXIT_INVALID
    result = rollout(world, spec, factory(world), seeds=[args.seed + k for k in range(args.runs)],
                     config=EpisodeConfig(record=bool(args.trajectory or args.movie)))
    wall = time.perf_counter() - start
    rows = [m.as_dict() | {"seed": args.seed + k} for k, m in enumerate(result.metrics)]
    if args.trajectory:
        t = result.trajectory
        np.savez_compressed(args.trajectory, positions=t.positions.astype(np.float32), alive=t.alive, group=t.group,
                            scenario=json.dumps(spec.to_dict()), policy=name, seeds=np.array([r["seed"] for r in rows]))
    if args.movie:
        from server.movie import MovieError, write_movie

        try:
            count = write_movie(args.movie, spec, result.trajectory)
        except MovieError as err:
            print(f"error {err}", file=sys.stderr)
            return EXIT_INVALID
        if not args.json:
            print(f"movie of run 1 (seed {args.seed}) written to {args.movie}: {count} frames")
    if args.json:
        print(json.dumps({"scenario": spec.name, "policy": name, "runs": rows, "wall_s": wall}, indent=1))
        return 0
    print(f"{spec.name} with {name}: {args.runs} run(s), {spec.horizon} steps, {wall:.2f} s")
    print("seed  R_0    R_∞    delivered  stuck  collisions  min sep")
    for r in rows:
        print(f"{r['seed']:<5} {r['R0']:.3f}  {r['Rinf']:.3f}  {r['delivered']:>9}  {r['stuck']:>5}  "
              f"{r['collisions']:>10}  {r['min_separation']:.3f}")
    print(f"mean  R_0 {_fmt_stat([r['R0'] for r in rows])}, R_∞ {_fmt_stat([r['Rinf'] for r in rows])}, "
          f"delivered {_fmt_stat([r['delivered'] for r in rows])}, stuck {_fmt_stat([r['stuck'] for r in rows])}")
    if args.trajectory:
        print(f"trajectory written to {args.trajectory}")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from sim.evaluate import EvaluationError, evaluate, report
    from sim.maps import Scenario

    files = json_files([args.scenarios])
    scenarios = [scenario_or_exit(str(f)) for f in files]
    if not scenarios:
        print(f"error {args.scenarios}: no scenario files", file=sys.stderr)
        return EXIT_INVALID
    policies = dict(policy(p) for p in args.policies.split(","))

    def progress(policy: str, scenario: str) -> None:
        if not args.quiet:
            print(f"  {policy}: {scenario}", file=sys.stderr, flush=True)

    try:
        results = evaluate([s for s in scenarios if isinstance(s, Scenario)], policies, runs=args.runs,
                           seed=args.seed, progress=progress)
    except EvaluationError as err:
        print(f"error {args.scenarios}: {err}", file=sys.stderr)
        return EXIT_INVALID
    results["scenario_dir"] = args.scenarios
    print(report(results, by=args.by))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


def cmd_choose(args: argparse.Namespace) -> int:
    from sim.evaluate import EvaluationError, report
    from sim.trial import choose, compose

    try:
        trial = _merged([_result(f) for f in args.trial])
        choice = choose(trial, args.candidates.split(","), args.margin)
        print(f"trial {', '.join(args.trial)}: seeds {trial['seed']}..{trial['seed'] + trial['runs'] - 1}")
        for scenario, c in choice.items():
            scores = ", ".join(f"{k} {v:.3f}" for k, v in c["Rinf"].items())
            print(f"{scenario}: {c['chosen']}  (R_inf {scores})")
        counts = {k: sum(c["chosen"] == k for c in choice.values()) for k in args.candidates.split(",")}
        print("chosen: " + ", ".join(f"{k} {n}" for k, n in counts.items()))
        if not args.evaluation:
            return 0
        evaluation = _merged([_result(f) for f in args.evaluation])
        composed = compose(evaluation, trial, choice, args.label)
    except (OSError, ValueError) as err:  # EvaluationError and JSONDecodeError are ValueErrors
        print(f"error: {err}", file=sys.stderr)
        return EXIT_INVALID
    print(report(composed, by="family"))
    if args.json:
        Path(args.json).write_text(json.dumps(composed, indent=1))
    return 0


def _result(path: str) -> dict:
    """An ``evaluate --json`` result, or EvaluationError naming the file and what it lacks."""
    from sim.evaluate import EvaluationError

    try:
        data = json.loads(Path(path).read_text())
    except json.JSONDecodeError as err:
        raise EvaluationError(f"{path}: not JSON ({err})") from None
    missing = [k for k in ("scenarios", "scenario_families", "runs", "seed", "per_scenario")
               if not isinstance(data, dict) or k not in data]
    if missing:
        raise EvaluationError(f"{path}: not a traffic-rules evaluate --json result (no {', '.join(missing)})")
    return data


def _merged(results: list[dict]) -> dict:
    """One evaluation result from several of the same scenarios, runs and seed (their policies side by side)."""
    from sim.evaluate import EvaluationError

    first = results[0]
    for r in results[1:]:
        if (r["scenarios"], r["runs"], r["seed"]) != (first["scenarios"], first["runs"], first["seed"]):
            raise EvaluationError("the evaluation files differ in their scenarios, runs or seed")
    return {**first, "per_scenario": {k: v for r in results for k, v in r["per_scenario"].items()}}


def add_parsers(sub) -> None:
    p = sub.add_parser("simulate", help="run a scenario with a policy and print the metrics")
    p.add_argument("scenario")
    p.add_argument("--policy", default="baseline", help="baseline | expert | a model directory (models/il)")
    p.add_argument("--runs", type=positive, default=1, help="seeded runs, simulated as one batch")
    p.add_argument("--seed", type=int, default=0, help="run k uses seed + k")
    p.add_argument("--trajectory", help="write positions per step to this .npz for playback")
    p.add_argument("--movie", metavar="OUT", help="write the first run as an animation: OUT.gif (Pillow) or "
                                                  "OUT.mp4 (needs imageio-ffmpeg)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=cmd_simulate)

    p = sub.add_parser("evaluate", help="Table I: policies on a scenario set, mean ± std over scenarios × runs")
    p.add_argument("--scenarios", required=True, help="folder of scenario files")
    p.add_argument("--policies", default="baseline,expert", help="comma-separated; NAME=TARGET names a policy")
    p.add_argument("--runs", type=positive, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--by", choices=["family"], help="also one table per family (the scenario's \"family\"; "
                   "files without one are \"unlabelled\")")
    p.add_argument("--json", metavar="OUT", help="write all results as JSON to OUT (per-family summaries always)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(run=cmd_evaluate)

    p = sub.add_parser("choose", help="a site trial: per scenario, the candidate rule with the best R_inf in a "
                                      "trial evaluation (evaluate --seed 100000 --runs K)")
    p.add_argument("trial", nargs="+", help="JSON of evaluate --json on the trial seeds (several: their policies "
                                            "side by side, same scenarios, runs and seed)")
    p.add_argument("--candidates", required=True, help="comma-separated policy names of the trial, simplest "
                                                       "first (ties and unscored maps go to the first)")
    p.add_argument("--evaluation", nargs="+", metavar="JSON", help="evaluate --json results on other seeds: "
                   "score the choice there (each scenario plays its chosen rule's episodes)")
    p.add_argument("--margin", type=float, default=0.0, help="a later candidate must beat the pick so far by more "
                                                             "than this R_inf on the trial (default 0)")
    p.add_argument("--label", default="trial", help="the composed policy's name (default trial)")
    p.add_argument("--json", metavar="OUT", help="write the composed result as JSON to OUT")
    p.set_defaults(run=cmd_choose)
