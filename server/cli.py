"""The ``traffic-rules`` command: parse arguments, call the library, print. Nothing else."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

EXIT_INVALID = 2


def _files(paths: Sequence[str]) -> list[Path]:
    """Expand directories to their ``*.json`` files, sorted; keep files as given."""
    out: list[Path] = []
    for p in map(Path, paths):
        out.extend(sorted(p.glob("*.json")) if p.is_dir() else [p])
    return out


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
    for path in _files(args.paths):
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


def _radius(value: str) -> float:
    r = float(value)
    if not 0 <= r < 1:
        raise argparse.ArgumentTypeError(f"radius must be in [0, 1), got {value}")
    return r


def _positive(value: str) -> int:
    n = int(value)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return n


def _spec_or_exit(path: str):
    """Load a map or scenario, or print its located error and exit 2."""
    from sim.maps import MapError, load

    try:
        return load(path)
    except MapError as err:
        print(f"error {path}: {err}", file=sys.stderr)
        raise SystemExit(EXIT_INVALID) from None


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

    spec = _spec_or_exit(args.file)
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

    spec = _spec_or_exit(args.map)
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


def _policy_factory(spec: str):
    """``baseline`` | ``expert`` | a model directory (``models/il``); ``NAME=TARGET`` names it.

    Returns:
        ``(name, factory)`` where ``factory(world)`` binds the policy to a map.
    """
    from sim.rules import BaselinePolicy, ExpertPolicy

    name, _, target = spec.partition("=")
    target = target or name
    known = {"baseline": BaselinePolicy, "expert": ExpertPolicy}
    if target in known:
        return name, known[target]
    if Path(target).is_dir():
        from model.policy import LearnedPolicy
        from model.weights import WeightsError, load

        try:
            net, _meta = load(target)
        except WeightsError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
        return name, lambda world: LearnedPolicy(world, net)
    raise argparse.ArgumentTypeError(f"unknown policy {target!r}: use baseline, expert or a model directory")


def _scenario_or_exit(path: str):
    from sim.maps import Scenario

    spec = _spec_or_exit(path)
    if not isinstance(spec, Scenario):
        print(f"error {path}: a map without groups cannot be simulated (add \"groups\")", file=sys.stderr)
        raise SystemExit(EXIT_INVALID)
    return spec


def _fmt_stat(values) -> str:
    import numpy as np

    a = np.asarray(values, dtype=np.float64)
    return f"{np.nanmean(a):.3f} ± {np.nanstd(a):.3f}"


def cmd_simulate(args: argparse.Namespace) -> int:
    import time

    import numpy as np

    from sim.episode import EpisodeConfig, rollout
    from sim.world import World

    spec = _scenario_or_exit(args.scenario)
    name, factory = _policy_factory(args.policy)
    world = World.for_scenario(spec)
    start = time.perf_counter()
    result = rollout(world, spec, factory(world), seeds=[args.seed + k for k in range(args.runs)],
                     config=EpisodeConfig(record=bool(args.trajectory)))
    wall = time.perf_counter() - start
    rows = [m.as_dict() | {"seed": args.seed + k} for k, m in enumerate(result.metrics)]
    if args.trajectory:
        t = result.trajectory
        np.savez_compressed(args.trajectory, positions=t.positions.astype(np.float32), alive=t.alive, group=t.group,
                            scenario=json.dumps(spec.to_dict()), policy=name, seeds=np.array([r["seed"] for r in rows]))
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
    from sim.evaluate import evaluate, table
    from sim.maps import Scenario

    files = _files([args.scenarios])
    scenarios = [_scenario_or_exit(str(f)) for f in files]
    if not scenarios:
        print(f"error {args.scenarios}: no scenario files", file=sys.stderr)
        return EXIT_INVALID
    policies = dict(_policy_factory(p) for p in args.policies.split(","))

    def progress(policy: str, scenario: str) -> None:
        if not args.quiet:
            print(f"  {policy}: {scenario}", file=sys.stderr, flush=True)

    results = evaluate([s for s in scenarios if isinstance(s, Scenario)], policies, runs=args.runs,
                       seed=args.seed, progress=progress)
    results["scenario_dir"] = args.scenarios
    print(table(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


def _training_sets(args: argparse.Namespace, apart: bool):
    """``(train, validation)`` scenarios of a training command, or None after printing why not.

    The test set is never a validation set; with ``apart`` the validation folder must not be the
    training folder either (RL validates on another set than it trains on).
    """
    if "scenarios/test" in Path(args.validation).resolve().as_posix():
        print(f"error {args.validation}: the test set must stay unseen; validate on another set", file=sys.stderr)
        return None
    if apart and Path(args.validation).resolve() == Path(args.scenarios).resolve():
        print(f"error {args.validation}: validation scenarios must be kept apart from the training set",
              file=sys.stderr)
        return None
    train_set = [_scenario_or_exit(str(f)) for f in _files([args.scenarios])]
    validation = [_scenario_or_exit(str(f)) for f in _files([args.validation])][:args.validation_count]
    if not train_set or not validation:
        print("error: no training or validation scenarios found", file=sys.stderr)
        return None
    return train_set, validation


def cmd_train_il(args: argparse.Namespace) -> int:
    import torch
    from tqdm import tqdm

    from model.training.imitation import CHECKPOINT_DIR, DaggerConfig, Hooks, initial_state, load_checkpoint, output_hooks, train

    # The net's ops are tiny: with two threads on two shared cores training ran 4× slower than one.
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    checkpoint = out / CHECKPOINT_DIR
    given = {k: v for k, v in {"rounds": args.rounds, "scenarios_per_round": args.scenarios_per_round,
                               "iterations": args.iterations, "seed": args.seed,
                               "runs_per_scenario": args.runs_per_scenario, "lr": args.lr,
                               "horizon": args.horizon}.items() if v is not None}
    if args.resume and (checkpoint / "latest.json").exists():
        state, saved = load_checkpoint(checkpoint)
        # Only the number of rounds may change on resume; anything else would be another run.
        clash = {k: (getattr(saved, k), v) for k, v in given.items() if k != "rounds" and getattr(saved, k) != v}
        if clash:
            print(f"error {checkpoint}: the run was started with other settings "
                  f"{ {k: a for k, (a, _) in clash.items()} }; resume without them", file=sys.stderr)
            return EXIT_INVALID
        config = replace(saved, **({"rounds": given["rounds"]} if "rounds" in given else {}))
    elif checkpoint.exists() and not args.resume:
        print(f"error {checkpoint}: a run exists there; pass --resume to continue it or choose another --out",
              file=sys.stderr)
        return EXIT_INVALID
    else:
        config = DaggerConfig(**given)
        state = initial_state(config)
    sets = _training_sets(args, apart=False)
    if sets is None:
        return EXIT_INVALID
    train_set, validation = sets
    agent = train_set[0].agent

    bar = tqdm(total=config.rounds, initial=state.round, desc="DAgger", unit="round", dynamic_ncols=True)

    def on_iteration(round_index: int, it: int, loss: float) -> None:
        if it % 50 == 0:
            bar.set_postfix_str(f"round {round_index} fit {it}/{config.iterations} loss {loss:.4f}")

    def on_phase(round_index: int, text: str) -> None:
        bar.set_postfix_str(f"round {round_index} {text}")

    def on_round(state, r: dict) -> None:
        bar.update(1)
        bar.write(f"round {r['round']:>3}  β {r['beta']:.3f}  data {r['dataset']} (+{r['new_samples']})  "
                  f"loss {r['loss_before']:.4f} -> {r['loss_after']:.4f}  val loss {r['val_loss']:.4f}  "
                  f"R_0 {r['R0']:.3f}  R_∞ {r['Rinf']:.3f}"
                  + (f" ({r['nonfinite']} episodes with undefined or -inf R_∞ left out)  " if r["nonfinite"] else "  ") +
                  f"[rollout {r['rollout_s']:.0f} s, fit {r['train_s']:.0f} s, validate {r['validate_s']:.0f} s]")

    hooks = Hooks(on_round=[*output_hooks(out, config, args.scenarios, agent.radius, agent.v_max), on_round],
                  on_iteration=on_iteration, on_phase=on_phase)
    try:
        state = train(train_set, validation, config, state=state, hooks=hooks)
    except KeyboardInterrupt:
        bar.close()
        print(f"interrupted in round {state.round}; {out} holds the last completed round, "
              "continue with --resume", file=sys.stderr)
        return 130
    bar.close()
    if state.history:
        last = state.history[-1]
        print(f"{state.round} rounds; validation R_0 {last['R0']:.3f}, R_∞ {last['Rinf']:.3f}; "
              f"weights, history.json and il_convergence.png in {out}")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from server.app import create_app
    from server.settings import Settings

    # Flags win over TRAFFIC_RULES_* variables; everything else comes from the environment.
    settings = Settings(**({"data_dir": args.data_dir} if args.data_dir else {}))
    print(f"data in {settings.data_dir}; admin routes "
          f"{'need the bearer token' if settings.api_token else 'disabled (set TRAFFIC_RULES_API_TOKEN)'}",
          file=sys.stderr, flush=True)
    uvicorn.run(create_app(settings), host=args.host, port=args.port, ws_max_size=settings.max_body_bytes,
                log_level=args.log_level)
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from server.viewer import scenario_files, serve

    scenarios = scenario_files([Path("scenarios/test"), Path("scenarios/examples")])
    start = next(iter(scenarios), None)
    if args.scenario:
        spec = _scenario_or_exit(args.scenario)
        start = next((k for k, p in scenarios.items() if p.resolve() == Path(args.scenario).resolve()), args.scenario)
        scenarios[start] = spec
    # Policies: the two rules, every shipped model, the one asked for, the service's.
    policies = dict(_policy_factory(p) for p in ("baseline", "expert"))
    shipped = {d.parent.resolve(): d.parent.name for d in sorted(Path("models").glob("*/model.json"))}
    for directory, label in shipped.items():
        try:
            policies[label] = _policy_factory(f"{label}={directory}")[1]
        except argparse.ArgumentTypeError as err:
            print(f"warning: {err}; not offered", file=sys.stderr)
    policy = None
    if args.policy:
        name, factory = _policy_factory(args.policy)
        target = args.policy.partition("=")[2] or args.policy
        policy = name if name in policies else shipped.get(Path(target).resolve(), name)
        policies.setdefault(policy, factory)
    if args.service:
        from server.client import ServiceClient, ServiceError, ServicePolicy, map_key, service_policies

        client = ServiceClient(args.service)
        try:
            row = client.map(args.map) if args.map else None
            known = {(map_key(row["map"]), row["model"]): row["id"]} if row and row["model"] else {}
            policies.update(service_policies(client, known))
        except ServiceError as err:
            print(f"error: {err}", file=sys.stderr)
            return EXIT_INVALID
        if row is not None:
            if row["kind"] != "scenario":
                print(f"error {args.service}: map {args.map} has no agent groups; upload a scenario to view it",
                      file=sys.stderr)
                return EXIT_INVALID
            from sim.maps import parse

            start = f"service/{row['name']} ({row['id']})"
            scenarios[start] = parse(row["map"])
            label = f"service map {row['id']}"

            def on_service_map(world, key=map_key(row["map"]), map_id=row["id"]):
                if map_key(world.spec.to_dict()) != key:
                    raise ValueError(f"{label} answers only on its own map (scenario {start!r})")
                return ServicePolicy(world, client, map_id, name=label)

            policies[label] = on_service_map
            policy = policy or label
    elif args.map:
        print("error: --map needs --service URL", file=sys.stderr)
        return EXIT_INVALID
    if start is None:
        print("error: no scenario given and none found under scenarios/", file=sys.stderr)
        return EXIT_INVALID
    overrides = {k: v for k, v in {"max_agents": args.max_agents, "horizon": args.horizon}.items() if v}
    serve(scenarios, policies, scenario=start, policy=policy or "baseline", host=args.host, port=args.port,
          seed=args.seed, overrides=overrides, play=not args.paused)
    return 0


def cmd_train_rl(args: argparse.Namespace) -> int:
    import torch
    from tqdm import tqdm

    from model.grnn import GRNN
    from model.training.rl import CHECKPOINT_DIR, Hooks, RLConfig, load_checkpoint, output_hooks, train
    from model.weights import WeightsError, load

    torch.set_num_threads(args.threads)
    out = Path(args.out)
    checkpoint = out / CHECKPOINT_DIR
    sets = _training_sets(args, apart=True)
    if sets is None:
        return EXIT_INVALID
    train_set, validation = sets
    state, init_net = None, None
    if args.resume and (checkpoint / "latest.json").exists():
        state, config, architecture = load_checkpoint(checkpoint)
        given = {k: v for k, v in {"seed": args.seed, "horizon": args.horizon, "population": args.population,
                                   "lr": args.lr}.items() if v is not None}
        saved = {"seed": config.seed, "horizon": config.horizon, "population": config.es.population,
                 "lr": config.es.lr}
        clash = {k: saved[k] for k, v in given.items() if saved[k] != v}
        if clash:
            print(f"error {checkpoint}: the run was started with other settings {clash}; resume without them",
                  file=sys.stderr)
            return EXIT_INVALID
        if args.iterations is not None:
            config = replace(config, iterations=args.iterations)
        net = GRNN(architecture)
    elif checkpoint.exists() and not args.resume:
        print(f"error {checkpoint}: a run exists there; pass --resume to continue it or choose another --out",
              file=sys.stderr)
        return EXIT_INVALID
    else:
        es = RLConfig().es
        if args.population is not None:
            es = replace(es, population=args.population)
        if args.lr is not None:
            es = replace(es, lr=args.lr, lr_after=min(args.lr, es.lr_after))
        init = args.init if args.init in ("pass-through", "random") else "il"
        config = RLConfig(es=es, init=init, **{k: v for k, v in {
            "iterations": args.iterations, "seed": args.seed, "horizon": args.horizon}.items() if v is not None})
        if init == "il":
            try:
                init_net, _ = load(args.init)
            except WeightsError as err:
                print(f"error {args.init}: {err}", file=sys.stderr)
                return EXIT_INVALID
        if init == "random":
            torch.manual_seed(config.seed)
        net = init_net if init_net is not None else GRNN()
    agent = train_set[0].agent
    evaluator = None
    if args.backend == "ray":
        from model.training.rl_ray import RayEvaluator

        evaluator = RayEvaluator(net, train_set, config, workers=args.workers)

    bar = tqdm(total=config.iterations, initial=state.es.iteration if state else 0, desc="ES", unit="it",
               dynamic_ncols=True)
    status = {"val": ""}

    def on_phase(t: int, text: str) -> None:
        bar.set_postfix_str(f"it {t} {text}")

    def on_iteration(st, r: dict) -> None:
        bar.update(1)
        if st.validation and st.validation[-1]["iteration"] >= r["iteration"]:
            v = st.validation[-1]
            status["val"] = f"val R_0 {v['R0']:.3f} R_∞ {v['Rinf']:.3f}"
            bar.write(f"it {v['iteration']:>5}  validation R_0 {v['R0']:.3f}  R_∞ {v['Rinf']:.3f}  "
                      f"stuck {v['stuck']:.1f}  collisions {v['collisions']}")
        bar.set_postfix_str(f"reward {r['reward_mean']:.3f} (max {r['reward_max']:.3f})  {status['val']}  "
                            f"α {r['alpha']:.2f}  η {r['lr']:.0e}")

    hooks = Hooks(on_iteration=[*output_hooks(out, config, net, args.scenarios, agent.radius, agent.v_max),
                                on_iteration], on_phase=on_phase)
    try:
        state = train(net, train_set, validation, config, state=state, evaluator=evaluator, hooks=hooks)
    except KeyboardInterrupt:
        bar.close()
        print(f"interrupted; {out} holds the last checkpoint (every {config.checkpoint_every} iterations), "
              "continue with --resume", file=sys.stderr)
        return 130
    finally:
        if evaluator is not None and hasattr(evaluator, "close"):
            evaluator.close()
    bar.close()
    if state.validation:
        last = state.validation[-1]
        print(f"{state.es.iteration} iterations; validation R_0 {last['R0']:.3f}, R_∞ {last['Rinf']:.3f}; "
              f"weights, history.json and rl_convergence.png in {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="traffic-rules", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("validate", help="validate map and scenario files (directories: their *.json)")
    p.add_argument("paths", nargs="+")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--summary", action="store_true", help="one line per directory instead of per file")
    p.set_defaults(run=cmd_validate)

    p = sub.add_parser("info", help="describe a map: size, free blocks, road cells, graph vertices")
    p.add_argument("file")
    p.add_argument("--radius", type=_radius, help="agent radius (default: the scenario's, else 0.3)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=cmd_info)

    p = sub.add_parser("path", help="shortest collision-free distances for start/goal pairs")
    p.add_argument("map")
    p.add_argument("--queries", required=True, help="JSON file [[[sx, sy], [gx, gy]], ...]")
    p.add_argument("--radius", type=_radius, help="agent radius; 0 gives plain geometric shortest paths")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=cmd_path)

    p = sub.add_parser("generate", help="generate a deterministic set of road-map scenarios")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--count", type=int, required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--prefix", help="scenario name prefix (default: the output folder's name)")
    p.add_argument("--force", action="store_true", help="overwrite files that differ")
    p.set_defaults(run=cmd_generate)

    p = sub.add_parser("simulate", help="run a scenario with a policy and print the metrics")
    p.add_argument("scenario")
    p.add_argument("--policy", default="baseline", help="baseline | expert | a model directory (models/il)")
    p.add_argument("--runs", type=_positive, default=1, help="seeded runs, simulated as one batch")
    p.add_argument("--seed", type=int, default=0, help="run k uses seed + k")
    p.add_argument("--trajectory", help="write positions per step to this .npz for playback")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=cmd_simulate)

    p = sub.add_parser("evaluate", help="Table I: policies on a scenario set, mean ± std over scenarios × runs")
    p.add_argument("--scenarios", required=True, help="folder of scenario files")
    p.add_argument("--policies", default="baseline,expert", help="comma-separated; NAME=TARGET names a policy")
    p.add_argument("--runs", type=_positive, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", metavar="OUT", help="write all results as JSON to OUT")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(run=cmd_evaluate)

    p = sub.add_parser("train-il", help="imitation learning (DAgger) of the GRNN from the road-rule expert")
    p.add_argument("--out", required=True, help="run directory: weights, checkpoint, history, plot")
    p.add_argument("--scenarios", default="scenarios/il_train", help="training scenario folder")
    p.add_argument("--validation", default="scenarios/rl_train", help="held-out validation scenario folder")
    p.add_argument("--validation-count", type=_positive, default=6, help="first N validation scenarios")
    p.add_argument("--rounds", type=_positive, help="DAgger rounds (default 20; may be raised on --resume)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    p.add_argument("--scenarios-per-round", type=_positive, help="training scenarios per round (default 24)")
    p.add_argument("--iterations", type=_positive, help="Adam steps per round (default 1000)")
    p.add_argument("--runs-per-scenario", type=_positive, help="seeded environments per scenario (default 2)")
    p.add_argument("--horizon", type=_positive, help="steps per rollout (default: the scenario's)")
    p.add_argument("--lr", type=float, help="Adam learning rate after round 0 (default 1e-4)")
    p.add_argument("--seed", type=int, help="seed of the run (default 0)")
    p.add_argument("--threads", type=_positive, default=1, help="torch CPU threads (default 1)")
    p.set_defaults(run=cmd_train_il)

    p = sub.add_parser("train-rl", help="reinforcement learning (evolution strategies) of the GRNN, no expert")
    p.add_argument("--out", required=True, help="run directory: weights, checkpoint, history, plot")
    p.add_argument("--scenarios", default="scenarios/rl_train", help="training scenario folder")
    p.add_argument("--validation", default="scenarios/il_train",
                   help="held-out validation folder (apart from the training and the test set)")
    p.add_argument("--validation-count", type=_positive, default=4, help="first N validation scenarios")
    p.add_argument("--iterations", type=_positive, help="ES iterations (default 3000; may be raised on --resume)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    p.add_argument("--population", type=_positive, help="perturbations per iteration, even (default 20)")
    p.add_argument("--lr", type=float, help="ES step size η before iteration 5000 (default: the paper's 2e-4)")
    p.add_argument("--init", default="pass-through",
                   help="'pass-through' (RFU fitted to return v̄, default), 'random', or a model directory "
                        "(an IL-initialised variant, labelled rl-es-from-il)")
    p.add_argument("--horizon", type=_positive, help="steps per rollout (default: the scenario's)")
    p.add_argument("--backend", choices=["inprocess", "ray"], default="inprocess",
                   help="where the population is simulated (ray: pip install 'traffic-rules[ray]')")
    p.add_argument("--workers", type=_positive, default=2, help="Ray workers (--backend ray)")
    p.add_argument("--seed", type=int, help="seed of the run (default 0)")
    p.add_argument("--threads", type=_positive, default=1, help="torch CPU threads (default 1)")
    p.set_defaults(run=cmd_train_rl)

    p = sub.add_parser("serve", help="run the HTTP service (maps, velocities, simulations, models, jobs)")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--data-dir", help="database and files (default: $TRAFFIC_RULES_DATA_DIR, "
                                      "else ~/.local/share/traffic-rules)")
    p.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    p.set_defaults(run=cmd_serve)

    p = sub.add_parser("view", help="live viewer in the browser (viser): a scenario stepped with a policy")
    p.add_argument("scenario", nargs="?", help="scenario file (default: the first of scenarios/test)")
    p.add_argument("--policy", help="baseline | expert | a model directory; NAME=TARGET names it (default baseline)")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-agents", type=_positive, help="override the scenario's max_agents (e.g. 240)")
    p.add_argument("--horizon", type=_positive, help="override the scenario's horizon")
    p.add_argument("--service", metavar="URL", help="a running service: its models join the policy dropdown "
                                                    "(using one uploads the map: needs TRAFFIC_RULES_API_TOKEN)")
    p.add_argument("--map", metavar="ID", help="with --service: view a scenario stored there, answered by its rule")
    p.add_argument("--paused", action="store_true", help="start paused")
    p.set_defaults(run=cmd_view)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except argparse.ArgumentTypeError as err:
        parser.error(str(err))  # exits 2 with the usage line



if __name__ == "__main__":
    sys.exit(main())
