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


def cmd_export(args: argparse.Namespace) -> int:
    from model import PolicyError
    from model.export import ExportOptions, TimeNeeded, export, rule_on

    spec = spec_or_exit(args.path)
    try:
        field = rule_on(spec, args.model, step=args.time)
    except TimeNeeded as err:
        raise argparse.ArgumentTypeError(f"{err}: --time STEP") from None
    except PolicyError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    options = ExportOptions(block_size=args.block_size, max_speed=args.max_speed, map_id=args.fleet_map_id)
    files = export(field, args.format, options)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, data in sorted(files.items()):
        (out / name).write_bytes(data)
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
                   help="a timed model's step to export its field at (required for a timed model; a static one "
                        "ignores it)")
    p.set_defaults(run=cmd_export)
