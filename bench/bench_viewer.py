"""Per-frame cost of the live viewer with a crowd of 240 agents (a script).

Run: ``.venv/bin/python bench/bench_viewer.py [--agents 240] [--policies baseline expert il] [--frames 150]
[--warmup 400] [--threads 1]``. A viser server runs headless with one connected websocket client
that only drains what it is sent (the network side of a browser, without its rendering). After
``--warmup`` steps, so that the crowd is as large as the scenario lets it get, each frame is timed
as the viewer's loop does it: one simulation step (``Episode.step``: spawn, policy, collision-free
move, deletions) and the scene update (positions, visibility and colours into the batched mesh
inside ``server.atomic()``, plus the readout of R_0 / R_∞ / delivered / stuck, refreshed four times
a second). Then the viewer's own background loop plays for ``--play-s`` seconds at 30 steps per
second and the steps it managed are counted: at 30 frames per second it keeps up when that count
is ``30 × play-s``.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np
import torch
import viser
from websockets.sync.client import connect

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model.policy import LearnedPolicy  # noqa: E402
from model.weights import load as load_model  # noqa: E402
from server.viewer import Viewer  # noqa: E402
from sim import BaselinePolicy, ExpertPolicy, load  # noqa: E402
from _machine import machine_info  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Drain:
    """A websocket client of the viser server that reads and counts every message."""

    def __init__(self, port: int):
        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None)
        self.bytes = 0
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            while True:
                self.bytes += len(self.ws.recv())
        except Exception:  # closed at the end of the run
            pass

    def close(self) -> None:
        self.ws.close()
        self.thread.join(5)


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scenarios/test_v1/test-016.json", help="the 32×32 test map")
    parser.add_argument("--agents", type=int, default=240, help="max_agents of the scenario")
    parser.add_argument("--policies", nargs="+", default=["baseline", "expert", "il"])
    parser.add_argument("--warmup", type=int, default=400)
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--play-s", type=float, default=5.0)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"machine: {machine_info(f'viser {viser.__version__}')}")
    print(f"command: python bench/bench_viewer.py {' '.join(sys.argv[1:])}\n")

    net = load_model(ROOT / "models" / "il")[0] if "il" in args.policies else None
    factories = {"baseline": BaselinePolicy, "expert": ExpertPolicy, "il": lambda world: LearnedPolicy(world, net)}
    spec = load(ROOT / args.scenario)
    horizon = args.warmup + args.frames + int(args.play_s * 40) + 10
    overrides = {"max_agents": args.agents, "horizon": horizon}
    print(f"{spec.name} ({spec.width}×{spec.height}), max_agents {args.agents}, one environment; "
          f"{args.frames} timed frames after {args.warmup} warm-up steps; ms per frame (median / p95)\n")
    print("| policy | alive | sim step ms | scene update ms | readout ms (4/s) | frame ms | frame p95 ms | "
          f"steps in {args.play_s:g} s at 30/s | KiB/frame |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in args.policies:
        server = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
        drain = Drain(server.get_port())
        viewer = Viewer(server, {spec.name: spec}, {name: factories[name]}, scenario=spec.name, policy=name,
                        overrides=overrides)
        viewer.step(args.warmup)
        viewer.playing = True  # the readout refreshes on its timer, as while playing
        sim_ms, scene_ms, readout_ms, alive = [], [], [], []
        sent = drain.bytes
        for _ in range(args.frames):
            start = time.perf_counter()
            viewer.episode.step()
            mid = time.perf_counter()
            viewer._update_scene()
            end = time.perf_counter()
            sim_ms.append((mid - start) * 1e3)
            scene_ms.append((end - mid) * 1e3)
            alive.append(int(viewer.episode.alive.sum()))
        for _ in range(20):
            start = time.perf_counter()
            viewer.gui_readout.content = viewer.readout()
            readout_ms.append((time.perf_counter() - start) * 1e3)
        time.sleep(0.5)  # let the drain catch up before reading its byte count
        kib = (drain.bytes - sent) / 1024 / args.frames
        frame = [a + b for a, b in zip(sim_ms, scene_ms)]

        viewer.speed = 30.0
        t0 = viewer.episode.t
        viewer.start()
        time.sleep(args.play_s)
        viewer.stop()
        played = viewer.episode.t - t0
        print(f"| {name} | {statistics.mean(alive):.0f} | {statistics.median(sim_ms):.1f} | "
              f"{statistics.median(scene_ms):.2f} | {statistics.median(readout_ms):.1f} | "
              f"{statistics.median(frame):.1f} | {_pct(frame, 95):.1f} | {played} / {int(30 * args.play_s)} | "
              f"{kib:.1f} |")
        drain.close()
        server.stop()


if __name__ == "__main__":
    main()
