"""Open job routes show no server paths or worker log text; the token shows everything."""

import json

from fastapi.testclient import TestClient

from server.app import create_app
from server.store import now
from tests.server.test_api import ADMIN, make_settings

SECRET = "Traceback: /opt/secret/worker.py line 3"


def test_jobs_without_the_token_hide_paths_and_log_text(tmp_path):
    settings = make_settings(tmp_path)
    with TestClient(create_app(settings)) as client:
        store = client.app.state.services.store
        folder = store.job_dir("j1")
        folder.mkdir()
        (folder / "log.txt").write_text(f"round 1 of 2\n{SECRET}\n")
        request = {"kind": "il", "config": {}, "scenarios": "train", "validation": "val",
                   "scenarios_path": str(tmp_path / "train"), "validation_path": str(tmp_path / "val")}
        store.insert("jobs", {"id": "j1", "kind": "il", "state": "failed", "request": request, "pid": 4242,
                              "model_id": None, "error": f"worker exited with status 1: {SECRET}",
                              "created": now(), "updated": now()})
        for headers in ({}, {"Authorization": "Bearer wrong"}):
            listed, one = client.get("/jobs", headers=headers).json(), client.get("/jobs/j1", headers=headers).json()
            with client.stream("GET", "/jobs/j1/events", headers=headers) as events:
                streamed = "".join(events.iter_text())
            for text in (json.dumps(listed), json.dumps(one), streamed):
                assert str(tmp_path) not in text and "secret" not in text, text
            assert one["error"] == "worker exited with status 1" and one["request"]["scenarios"] == "train"
            assert "status" not in one["progress"] and "scenarios_path" not in listed[0]["request"]
        full = client.get("/jobs/j1", headers=ADMIN).json()
        assert SECRET in full["error"] and full["progress"]["status"] == SECRET
        assert full["request"]["scenarios_path"] == str(tmp_path / "train")
