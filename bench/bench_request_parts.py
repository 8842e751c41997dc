"""Where one ``POST /maps/{id}/velocities`` spends its server time, part by part, in process.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python bench/bench_request_parts.py [--agents 240] [--reps 300]``.
Builds the app (``create_app``) on a temporary data directory, uploads ``scenarios/test_v1/test-016.json``
with the default shipped model, then times the route's parts on one goal-form body, median over
``--reps``: JSON parse, request validation (``VelocitiesIn``), the agent arrays, the velocities
(distinct goals, ``SP``, the RFU) and the response encoding. HTTP and the client are not in it:
``bench/bench_service.py`` measures the whole request.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from _machine import machine_info  # noqa: E402
from bench_service import agents  # noqa: E402
from fastapi.testclient import TestClient  # noqa: E402

from server.app import create_app  # noqa: E402
from server.deps import agent_arrays  # noqa: E402
from server.schemas import VelocitiesIn  # noqa: E402
from server.settings import Settings  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=240)
    parser.add_argument("--reps", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(machine_info())
    print(f"command: python bench/bench_request_parts.py {' '.join(sys.argv[1:])}\n")
    settings = Settings(data_dir=tempfile.mkdtemp(prefix="bench-parts-"), api_token="bench")
    app = create_app(settings)
    with TestClient(app):
        spec = json.loads((ROOT / "scenarios" / "test_v1" / "test-016.json").read_text())
        maps = app.state.services.maps
        m = maps.loaded(maps.create(spec, None)["id"])
        goals = np.array([g["goal"] for g in spec["groups"]])
        text = json.dumps({"agents": agents(m.world, goals, args.agents, "goal", np.random.default_rng(0))})
        parts = {name: [] for name in ("JSON parse", "validation", "agent arrays", "velocities", "response encoding")}
        for _ in range(args.reps):
            t0 = time.perf_counter()
            raw = json.loads(text)
            t1 = time.perf_counter()
            body = VelocitiesIn.model_validate(raw)
            t2 = time.perf_counter()
            batch = agent_arrays(body, settings)
            t3 = time.perf_counter()
            v = maps.velocities(m, *batch)
            t4 = time.perf_counter()
            json.dumps({"velocities": v.tolist(), "rule": m.rule})
            t5 = time.perf_counter()
            for name, a, b in zip(parts, (t0, t1, t2, t3, t4), (t1, t2, t3, t4, t5)):
                parts[name].append(1e3 * (b - a))
    print(f"| part ({args.agents} agents, goal form, map test-016, rule {m.rule}) | median ms |\n|---|---:|")
    for name, ms in parts.items():
        print(f"| {name} | {statistics.median(ms):.3f} |")


if __name__ == "__main__":
    main()
