"""``export``: a rule out to fleet standards (VDA 5050, Nav2, Open-RMF), written into a folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from server.cli.common import spec_or_exit

FORMATS = ("vda5050", "nav2", "rmf")  # model.export.FORMATS, without importing torch for --help


def _positive_float(value: str) -> float:
    x = float(value)
    if not 0 < x < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {value}")
    return x


def _time(value: str) -> float:
    x = float(value)
    if not 0 <= x <= 1e12:  # NaN fails too
        raise argparse.ArgumentTypeError(f"must be a step in [0, 1e12], got {value}")
    return x


def _phases(value: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer (a number of phases), got {value}") from None


# The option behind each input a phase plan may refuse (model.export.PlanError.field).
_PLAN_OPTIONS = {"phases": "--phases", "start": "--time", "seconds_per_step": "--steps-per-second",
                 "format": "--format"}


def _write(out: Path, files: dict[str, bytes]) -> None:
    for name, data in sorted(files.items()):
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_bytes(data)


def cmd_export(args: argparse.Namespace) -> int:
    from model import PolicyError
    from model.export import ExportOptions, PlanError, TimeNeeded, export, phase_plan, policy_on, rule_on

    spec = spec_or_exit(args.path)
    options = ExportOptions(block_size=args.block_size, max_speed=args.max_speed, map_id=args.fleet_map_id)
    out = Path(args.out)
    try:
        if args.phases is not None:
            world, policy, label = policy_on(spec, args.model)
            files = phase_plan(world, policy, args.format, options, phases=args.phases, start=args.time or 0.0,
                               seconds_per_step=1 / args.steps_per_second, rule=label)
        else:
            field = rule_on(spec, args.model, step=args.time)
            files = export(field, args.format, options)
    except TimeNeeded as err:
        raise argparse.ArgumentTypeError(f"{err}: --time STEP (or --phases N for the whole cycle)") from None
    except PlanError as err:
        raise argparse.ArgumentTypeError(f"{_PLAN_OPTIONS.get(err.field, err.field)}: {err}") from None
    except PolicyError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    out.mkdir(parents=True, exist_ok=True)
    _write(out, files)
    if args.phases is not None:
        period = policy.net.config.period
        print(f"{spec.name} with {label}: a plan of {args.phases} phases of {period / args.phases:g} steps over its "
              f"period of {period} from step {args.time or 0:g} -> {args.format}: schedule.json and "
              f"{args.phases} phase folders in {out}")
        return 0
    counts = ", ".join(f"{n} {k.replace('_', '-')}" for k, n in field.counts().items())
    at = "" if field.period is None else f" at step {field.step:g} (phase {field.step % field.period:g}/{field.period})"
    print(f"{spec.name} with {field.rule}{at}: {field.world.grid.count} blocks ({counts}) -> {args.format}: "
          f"{', '.join(sorted(files))} in {out}")
    return 0


def add_parsers(sub) -> None:
    p = sub.add_parser("export", help="write a rule as VDA 5050 zones, a Nav2 route graph + speed mask, or RMF lanes")
    p.add_argument("path", metavar="SCENARIO_OR_MAP")
    p.add_argument("--model", required=True, help="a model directory (models/rl) or baseline")
    p.add_argument("--format", required=True, choices=FORMATS)
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write the files into (created)")
    p.add_argument("--block-size", type=_positive_float, default=1.0, help="metres per block (default 1)")
    p.add_argument("--max-speed", type=_positive_float, default=1.0,
                   help="the robots' full speed in m/s, for absolute speed limits (default 1)")
    p.add_argument("--fleet-map-id", help="the fleet's id of the map (VDA 5050 mapId; default the map's name)")
    p.add_argument("--time", type=_time, metavar="STEP",
                   help="a timed model's step to export its field at (required for a timed model without --phases; "
                        "a static one ignores it); with --phases, the plan's start step t0 (default 0)")
    p.add_argument("--phases", type=_phases, metavar="N",
                   help="a timed model's whole cycle as a phase plan: N equal windows (2 to min(period, 120)), "
                        "each exported at its middle step into phase-KK/, and schedule.json")
    p.add_argument("--steps-per-second", type=_positive_float, default=5.0, metavar="R",
                   help="with --phases: the fleet's clock, for the schedule's seconds (default 5, the service's "
                        "TRAFFIC_RULES_STEPS_PER_SECOND default)")
    p.set_defaults(run=cmd_export)
