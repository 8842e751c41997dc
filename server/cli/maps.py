"""Map commands: ``validate``, ``info``, ``path`` and ``generate``."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from server.cli.common import EXIT_INVALID, agent_radius, json_files, positive, spec_or_exit


def _describe(spec) -> str:
    from sim.maps import Scenario

    kind = "scenario" if isinstance(spec, Scenario) else "map"
    text = f"{kind} {spec.name!r} {spec.width}×{spec.height}, {len(spec.obstacles)} obstacles"
    if isinstance(spec, Scenario):
        text += f", {len(spec.groups)} groups, max_agents {spec.max_agents}, horizon {spec.horizon}"
    return text


def cmd_validate(args: argparse.Namespace) -> int:
    from sim.maps import MapError, Scenario, load

    results = []
    for path in json_files(args.paths):
        try:
            spec = load(path)
        except MapError as err:
            results.append({"file": str(path), "ok": False, "errors": [f"{l}: {m}" if l else m for l, m in err.errors]})
            continue
        results.append({
            "file": str(path), "ok": True, "kind": "scenario" if isinstance(spec, Scenario) else "map",
            "name": spec.name, "width": spec.width, "height": spec.height, "obstacles": len(spec.obstacles),
            "groups": len(spec.groups) if isinstance(spec, Scenario) else 0, "summary": _describe(spec),
        })
    bad = sum(not r["ok"] for r in results)
    if args.json:
        print(json.dumps({"files": results, "valid": len(results) - bad, "invalid": bad}, indent=1))
    else:
        for r in results:
            if r["ok"] and not args.summary:
                print(f"ok    {r['file']}: {r['summary']}")
            elif not r["ok"]:
                print(f"error {r['file']}: {'; '.join(r['errors'])}")
        if args.summary:
            _print_summary(args.paths, results)
        print(f"{len(results)} files: {len(results) - bad} valid, {bad} invalid")
    if not results:
        print("no files found", file=sys.stderr)
        return EXIT_INVALID
    return EXIT_INVALID if bad else 0


def _print_summary(paths: Sequence[str], results: list[dict]) -> None:
    for root in paths:
        rows = [r for r in results if r["ok"] and Path(r["file"]).parent == Path(root)] if Path(root).is_dir() \
            else [r for r in results if r["ok"] and r["file"] == root]
        if not rows:
            continue
        sizes = [r["width"] * r["height"] for r in rows]
        groups = [r["groups"] for r in rows]
        print(f"{root}: {len(rows)} valid files, sizes {min(sizes)}–{max(sizes)} blocks, "
              f"{min(groups)}–{max(groups)} groups per scenario")


def _graph(spec, radius: float | None):
    """The visibility graph for ``--radius``, else the scenario's agent radius, else 0.3."""
    from sim.maps import Scenario
    from sim.paths import VisibilityGraph

    if radius is None:
        radius = spec.agent.radius if isinstance(spec, Scenario) else 0.3
    return radius, VisibilityGraph.build(spec.width, spec.height, spec.obstacle_array(), radius)


def cmd_info(args: argparse.Namespace) -> int:
    from sim.blocks import BlockGrid, CellType
    from sim.maps import Scenario

    spec = spec_or_exit(args.file)
    grid = BlockGrid.from_map(spec)
    radius, graph = _graph(spec, args.radius)
    types = grid.cell_types()
    cells = None if types is None else {t.name.lower(): int((types == t).sum()) for t in CellType if t}
    info = {
        "file": str(args.file), "kind": "scenario" if isinstance(spec, Scenario) else "map", "name": spec.name,
        "width": spec.width, "height": spec.height, "obstacles": len(spec.obstacles),
        "free_blocks": grid.count, "road_map": types is not None, "cells": cells,
        "radius": radius, "graph_vertices": len(graph.vertices),
    }
    if isinstance(spec, Scenario):
        info.update(groups=len(spec.groups), max_agents=spec.max_agents, horizon=spec.horizon,
                    agent=spec.agent.model_dump())
    if args.json:
        print(json.dumps(info, indent=1))
        return 0
    print(f"{_describe(spec)}")
    print(f"free blocks: {grid.count} of {spec.width * spec.height}")
    print("cells: " + (", ".join(f"{k} {v}" for k, v in cells.items()) if cells else "not a road map"))
    print(f"visibility graph: {len(graph.vertices)} vertices (agent radius {radius})")
    return 0


def cmd_path(args: argparse.Namespace) -> int:
    import numpy as np

    spec = spec_or_exit(args.map)
    try:
        queries = np.asarray(json.loads(Path(args.queries).read_text()), dtype=np.float64)
    except (OSError, ValueError) as err:
        print(f"error {args.queries}: cannot read queries ({err})", file=sys.stderr)
        return EXIT_INVALID
    if queries.ndim != 3 or queries.shape[1:] != (2, 2) or not np.isfinite(queries).all():
        print(f"error {args.queries}: expected [[[sx, sy], [gx, gy]], ...] of finite numbers, "
              f"got an array of shape {list(queries.shape)}", file=sys.stderr)
        return EXIT_INVALID
    radius, graph = _graph(spec, args.radius)
    dist = graph.distance(queries[:, 0], queries[:, 1])
    out = [None if not np.isfinite(d) else float(d) for d in dist]
    if args.json:
        print(json.dumps({"radius": radius, "distances": out}))
    else:
        for (s, g), d in zip(queries.tolist(), out):
            print(f"{s} -> {g}: {'unreachable' if d is None else f'{d:.6f}'}")
    return 0


def cmd_generate(args: argparse.Namespace) -> int:
    if args.manifest:
        return _generate_manifest(args)
    from sim.generator import SetClash, generate, write_set

    missing = [f"--{k}" for k in ("seed", "count", "out") if getattr(args, k) is None]
    if missing:
        raise argparse.ArgumentTypeError(f"generate needs {', '.join(missing)} (or --manifest)")
    if args.only:
        raise argparse.ArgumentTypeError("--only selects sets of a --manifest")
    out = Path(args.out)
    prefix = args.prefix or out.name.replace("_", "-")
    sizes = None if args.min_size is None and args.max_size is None else (args.min_size or 12, args.max_size or 32)
    try:
        scenarios = generate(args.family, args.seed, args.count, prefix, sizes=sizes,
                             densities=args.densities and tuple(args.densities), agents=args.agents and tuple(args.agents))
        write_set(out, scenarios, force=args.force)
    except SetClash as err:
        print(f"error {err}", file=sys.stderr)
        return EXIT_INVALID
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    print(f"wrote {len(scenarios)} scenarios to {out} (family {args.family}, seed {args.seed}, prefix {prefix!r})")
    return 0


def _generate_manifest(args: argparse.Namespace) -> int:
    from collections import Counter

    from sim.generator import SetClash, build_sets, load_manifest, write_set

    given = [f"--{k.replace('_', '-')}" for k in ("seed", "count", "out", "prefix", "min_size", "max_size",
                                                  "densities", "agents") if getattr(args, k) is not None]
    if given or args.family != "roads_v1":
        raise argparse.ArgumentTypeError(f"--manifest takes its sets from the file; drop {given or ['--family']}")
    try:
        manifest = load_manifest(args.manifest)
        chosen = [manifest.named(n) for n in (args.only or [s.name for s in manifest.sets])]
        built = build_sets(manifest, [spec.name for spec in chosen])
    except (ValueError, KeyError) as err:
        print(f"error {err}", file=sys.stderr)
        return EXIT_INVALID
    root = Path(args.manifest).parent
    for spec in chosen:
        scenarios = built[spec.name]
        try:
            write_set(root / spec.name, scenarios, force=args.force, prune=True)
        except SetClash as err:
            print(f"error {err}", file=sys.stderr)
            return EXIT_INVALID
        families = ", ".join(f"{f} {n}" for f, n in Counter(s["family"] for s in scenarios).items())
        print(f"wrote {len(scenarios)} scenarios to {root / spec.name} (seed {spec.seed}; {families})")
    return 0


def add_parsers(sub) -> None:
    p = sub.add_parser("validate", help="validate map and scenario files (directories: their *.json)")
    p.add_argument("paths", nargs="+")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--summary", action="store_true", help="one line per directory instead of per file")
    p.set_defaults(run=cmd_validate)

    p = sub.add_parser("info", help="describe a map: size, free blocks, road cells, graph vertices")
    p.add_argument("file")
    p.add_argument("--radius", type=agent_radius, help="agent radius (default: the scenario's, else 0.3)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=cmd_info)

    p = sub.add_parser("path", help="shortest collision-free distances for start/goal pairs")
    p.add_argument("map")
    p.add_argument("--queries", required=True, help="JSON file [[[sx, sy], [gx, gy]], ...]")
    p.add_argument("--radius", type=agent_radius, help="agent radius; 0 gives plain geometric shortest paths")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=cmd_path)

    p = sub.add_parser("generate", help="generate a deterministic set of scenarios: one family, or the sets of a manifest")
    p.add_argument("--family", default="roads_v1", help="map family (default roads_v1, the v1 road maps)")
    p.add_argument("--seed", type=int)
    p.add_argument("--count", type=positive)
    p.add_argument("--out")
    p.add_argument("--prefix", help="scenario name prefix (default: the output folder's name)")
    p.add_argument("--min-size", type=int, help="least side in blocks (even; default 12)")
    p.add_argument("--max-size", type=int, help="largest side in blocks (even; default 32)")
    p.add_argument("--densities", type=float, nargs=2, metavar=("LO", "HI"),
                   help="agents per free block, drawn per scenario (v2 families; default 0.1 0.3)")
    p.add_argument("--agents", type=int, nargs=2, metavar=("LO", "HI"), help="crowd bounds (v2 families; default 20 240)")
    p.add_argument("--manifest", help="regenerate the sets of this manifest (e.g. scenarios/sets.json), "
                                      "each into the folder of its name beside the file")
    p.add_argument("--only", action="append", metavar="SET", help="with --manifest: just this set (repeatable)")
    p.add_argument("--force", action="store_true", help="overwrite files that differ (with --manifest: and delete stale ones)")
    p.set_defaults(run=cmd_generate)
