"""Storage failures (full or read-only data volume) answer 507 and leave nothing half-made; orphans go at start.

Tests run as root, where chmod does not stop writes, so a failing volume is simulated by making
the store's writes raise what the kernel would (ENOSPC, EROFS).
"""

import errno
import json
import sqlite3

import pytest
from fastapi.testclient import TestClient

import server.store
from server.app import create_app
# The service's own fixtures (settings, client), shared rather than written again.
from tests.server.test_api import ADMIN, PLUS, client, make_settings, settings, tiny_model  # noqa: F401


def _fail(code):
    def fail(*args, **kwargs):
        raise OSError(code, f"simulated: {errno.errorcode[code]}")
    return fail


def _dirs(settings, sub):
    return sorted(p.name for p in (settings.data_dir / sub).iterdir())


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS])
def test_a_map_that_cannot_be_written_is_507_and_leaves_nothing(client, settings, monkeypatch, code):
    monkeypatch.setattr(server.store.files, "atomic_write", _fail(code))
    r = client.post("/maps", json={"map": PLUS}, headers=ADMIN)
    assert r.status_code == 507 and "hidden states" in r.json()["detail"], r.text
    assert _dirs(settings, "maps") == [] and client.get("/maps").json() == []


class _FullDb:
    """The database connection of a full volume: reads work, inserts fail as SQLite's do."""

    def __init__(self, db):
        self.db = db

    def execute(self, sql, args=()):
        if sql.startswith("INSERT"):
            raise sqlite3.OperationalError("database or disk is full")
        return self.db.execute(sql, args)


def test_a_row_that_cannot_be_committed_is_507_and_its_files_go(client, settings, monkeypatch, tmp_path):
    store = client.app.state.services.store
    monkeypatch.setattr(store, "_db", _FullDb(store._db))
    r = client.post("/maps", json={"map": PLUS}, headers=ADMIN)
    assert r.status_code == 507 and "disk is full" in r.json()["detail"]
    assert _dirs(settings, "maps") == []
    good = tiny_model(tmp_path / "good")
    files = {"weights": ("model.safetensors", (good / "model.safetensors").read_bytes()),
             "sidecar": ("model.json", (good / "model.json").read_bytes())}
    r = client.post("/models", files=files, headers=ADMIN)
    assert r.status_code == 507 and _dirs(settings, "models") == ["tiny"] and _dirs(settings, "tmp") == []


def test_a_model_that_cannot_be_written_is_507_and_leaves_nothing(client, settings, monkeypatch, tmp_path):
    good = tiny_model(tmp_path / "good")
    files = {"weights": ("model.safetensors", (good / "model.safetensors").read_bytes()),
             "sidecar": ("model.json", (good / "model.json").read_bytes())}
    monkeypatch.setattr(server.store.os, "replace", _fail(errno.EROFS))
    r = client.post("/models", files=files, headers=ADMIN)
    assert r.status_code == 507 and "read-only" in r.json()["detail"], r.text
    assert _dirs(settings, "models") == ["tiny"] and _dirs(settings, "tmp") == []
    assert [m["id"] for m in client.get("/models").json()] == ["tiny"]


def test_start_removes_orphan_directories(settings):
    with TestClient(create_app(settings)) as client:
        kept = client.post("/maps", json={"map": PLUS}, headers=ADMIN).json()["id"]
    for sub in ("maps", "models", "jobs"):
        (settings.data_dir / sub / "orphan").mkdir()
        (settings.data_dir / sub / "orphan" / "file").write_text("left by a crash")
    with TestClient(create_app(settings)) as client:
        assert client.get(f"/maps/{kept}").status_code == 200
        assert client.post(f"/maps/{kept}/velocities", json={"agents": [
            {"position": [2.5, 0.5], "goal": [3.5, 5.5]}]}).json()["status"] == ["ok"]
    assert _dirs(settings, "maps") == [kept] and _dirs(settings, "models") == ["tiny"]
    assert _dirs(settings, "jobs") == []


def test_delete_removes_every_file_of_the_map(client, settings):
    map_id = client.post("/maps", json={"map": PLUS}, headers=ADMIN).json()["id"]
    folder = settings.data_dir / "maps" / map_id
    assert (folder / "hidden.npy").exists()
    (folder / ".hidden.npy.x.tmp").write_bytes(b"a write a crash cut short")
    client.get(f"/maps/{map_id}/rules")  # loaded (cached) too
    assert client.delete(f"/maps/{map_id}", headers=ADMIN).status_code == 204
    assert not folder.exists() and _dirs(settings, "maps") == []
    assert client.get(f"/maps/{map_id}/rules").status_code == 404


def test_a_job_whose_directory_cannot_be_made_is_507(client, settings, monkeypatch):
    for name in ("train", "val"):
        (settings.scenarios_root / name).mkdir()
        (settings.scenarios_root / name / "plus.json").write_text(json.dumps(PLUS))
    monkeypatch.setattr(server.store.Path, "mkdir", _fail(errno.ENOSPC))
    r = client.post("/jobs", json={"kind": "il", "scenarios": "train", "validation": "val"}, headers=ADMIN)
    assert r.status_code == 507 and "run directory" in r.json()["detail"], r.text
    assert client.get("/jobs").json() == [] and _dirs(settings, "jobs") == []
