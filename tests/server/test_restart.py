"""Nothing is lost: the real server process, killed with SIGKILL and started again, keeps its state.

Maps, their hidden states (compared through the rules output), models and jobs survive; a job
whose worker outlived the server is adopted, one whose worker died too becomes ``interrupted``
and resumes from its checkpoint.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import torch

from model.grnn import GRNN, GRNNConfig
from model.weights import ModelMeta, save

ROOT = Path(__file__).resolve().parents[2]
TOKEN = "restart-token"
ADMIN = {"Authorization": f"Bearer {TOKEN}"}
PLUS = {
    "version": 1, "name": "plus", "width": 6, "height": 6,
    "obstacles": [[0, 0, 2, 2], [4, 0, 6, 2], [0, 4, 2, 6], [4, 4, 6, 6]],
    "groups": [{"start": [0.5, 2.5], "goal": [5.5, 3.5]}, {"start": [5.5, 3.5], "goal": [0.5, 2.5]}],
    "max_agents": 4, "horizon": 40,
}
TINY_IL = {"rounds": 500, "scenarios_per_round": 1, "iterations": 5, "runs_per_scenario": 1, "horizon": 20,
           "validation_count": 1}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``python -m server.cli serve`` on a free port, as a user starts it."""

    def __init__(self, tmp: Path):
        self.tmp, self.port, self.proc = tmp, _free_port(), None
        self.env = {**os.environ, "TRAFFIC_RULES_API_TOKEN": TOKEN, "TRAFFIC_RULES_DEFAULT_MODEL": "tiny",
                    "TRAFFIC_RULES_SHIPPED_MODELS_DIR": str(tmp / "shipped"),
                    "TRAFFIC_RULES_SCENARIOS_ROOT": str(tmp), "TRAFFIC_RULES_JOB_POLL_S": "0.1"}

    def start(self) -> httpx.Client:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "serve", "--port", str(self.port), "--data-dir",
             str(self.tmp / "data"), "--log-level", "warning"], cwd=ROOT, env=self.env,
            stdout=subprocess.DEVNULL, stderr=open(self.tmp / "server.log", "ab"))
        client = httpx.Client(base_url=f"http://127.0.0.1:{self.port}", timeout=30)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, (self.tmp / "server.log").read_text()
            try:
                if client.get("/health").status_code == 200:
                    return client
            except httpx.TransportError:
                time.sleep(0.2)
        raise AssertionError("server did not start: " + (self.tmp / "server.log").read_text())

    def kill(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()


def _kill_group(pid: int) -> None:
    try:
        os.killpg(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _wait_round(client, job_id, at_least=1, timeout=60):
    deadline = time.monotonic() + timeout
    while (job := client.get(f"/jobs/{job_id}").json())["progress"]["round"] < at_least:
        assert time.monotonic() < deadline, job
        time.sleep(0.2)
    return job


def test_sigkill_and_restart_keeps_everything(tmp_path):
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        save(tmp_path / "shipped" / "tiny", GRNN(GRNNConfig(k=2)), ModelMeta(radius=0.3, v_max=0.2, git_hash="test"))
    for name in ("train", "val"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "plus.json").write_text(json.dumps(PLUS))
    server = Server(tmp_path)
    workers = []
    try:
        c = server.start()
        map_id = c.post("/maps", json={"map": PLUS}, headers=ADMIN).json()["id"]
        rules = c.get(f"/maps/{map_id}/rules").json()
        query = {"agents": [{"position": [2.5, 0.5], "goal": [3.5, 5.5]}]}
        velocities = c.post(f"/maps/{map_id}/velocities", json=query).json()
        # The real uvicorn process serves the stream too (TestClient would not notice a missing
        # WebSocket library).
        from websockets.sync.client import connect

        with connect(f"ws://127.0.0.1:{server.port}/maps/{map_id}/stream") as ws:
            ws.send(json.dumps(query))
            assert json.loads(ws.recv()) == velocities
        job = c.post("/jobs", json={"kind": "il", "config": TINY_IL, "scenarios": "train", "validation": "val"},
                     headers=ADMIN).json()
        workers.append(job["pid"])
        _wait_round(c, job["id"])

        server.kill()
        c = server.start()
        assert [m["id"] for m in c.get("/maps").json()] == [map_id]
        assert c.get(f"/maps/{map_id}/rules").json() == rules  # hidden states read back bit for bit
        assert c.post(f"/maps/{map_id}/velocities", json=query).json() == velocities
        assert [m["id"] for m in c.get("/models").json()] == ["tiny"]
        adopted = c.get(f"/jobs/{job['id']}").json()
        assert adopted["state"] == "running" and adopted["pid"] == job["pid"]  # its worker outlived the server
        rounds = adopted["progress"]["round"]
        _wait_round(c, job["id"], rounds + 1)  # and is still followed

        server.kill()
        _kill_group(job["pid"])  # now the worker dies too
        c = server.start()
        gone = c.get(f"/jobs/{job['id']}").json()
        assert gone["state"] == "interrupted" and gone["history"], gone
        resumed = c.post(f"/jobs/{job['id']}/resume", headers=ADMIN).json()
        workers.append(resumed["pid"])
        assert resumed["state"] == "running"
        _wait_round(c, job["id"], len(gone["history"]) + 1)
        assert c.delete(f"/jobs/{job['id']}", headers=ADMIN).json()["state"] == "cancelled"
        assert c.get(f"/maps/{map_id}/rules").json() == rules
    finally:
        if server.proc and server.proc.poll() is None:
            server.kill()
        for pid in workers:
            _kill_group(pid)
