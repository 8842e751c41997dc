"""Map commands: ``validate``, ``info``, ``path`` and ``generate``."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from server.cli.common import EXIT_INVALID, agent_radius, json_files, spec_or_exit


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
    from sim.generator import generate_set
    from sim.maps import dumps, parse_scenario, save

    out = Path(args.out)
    prefix = args.prefix or out.name.replace("_", "-")
    specs = [parse_scenario(d) for d in generate_set(args.seed, args.count, prefix)]
    targets = [out / f"{s.name}.json" for s in specs]
    clash = [t for t, s in zip(targets, specs) if t.exists() and t.read_text() != dumps(s)]
    if clash and not args.force:
        print(f"error {clash[0]}: exists with other content ({len(clash)} such files); "
              "pass --force to overwrite", file=sys.stderr)
        return EXIT_INVALID
    out.mkdir(parents=True, exist_ok=True)
    for target, spec in zip(targets, specs):
        save(spec, target)
    print(f"wrote {len(specs)} scenarios to {out} (seed {args.seed}, prefix {prefix!r})")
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

    p = sub.add_parser("generate", help="generate a deterministic set of road-map scenarios")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--count", type=int, required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--prefix", help="scenario name prefix (default: the output folder's name)")
    p.add_argument("--force", action="store_true", help="overwrite files that differ")
    p.set_defaults(run=cmd_generate)
