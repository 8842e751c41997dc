"""Model sidecars with absurd sizes are refused at upload, before the net is built (server.services.sidecar)."""

import json

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from tests.server.test_api import ADMIN, make_settings, tiny_model


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(make_settings(tmp_path))) as c:
        yield c


def _upload(client, directory, edit=None, raw=None):
    side = json.loads((directory / "model.json").read_text())
    if edit:
        edit(side)
    files = {"weights": ("model.safetensors", (directory / "model.safetensors").read_bytes()),
             "sidecar": ("model.json", raw if raw is not None else json.dumps(side).encode())}
    return client.post("/models", files=files, headers=ADMIN)


def _nested(depth):
    return "[" * depth + "]" * depth


@pytest.mark.parametrize("edit, words", [
    (lambda s: s["architecture"].update(k=10**9), ["architecture.k", "1000000000", "64"]),
    (lambda s: s["architecture"].update(hidden=10**7), ["architecture.hidden", "10000000", "512"]),
    (lambda s: s["agent"].update(v_max=1e300), ["agent.v_max", "1e+300"]),
    (lambda s: s["agent"].update(radius=5.0), ["agent.radius", "5.0"]),
    (lambda s: s.update(metrics={"a": json.loads(_nested(40))}), ["nested more than 16"]),
])
def test_absurd_sizes_are_422_before_any_allocation(client, tmp_path, edit, words):
    # The weights' checksum still matches: without the bounds the loader would build the net.
    r = _upload(client, tiny_model(tmp_path / "m"), edit)
    assert r.status_code == 422, r.text
    (item,) = r.json()["detail"]
    assert item["loc"] == "model.json" and all(w in item["msg"] for w in words), item
    assert [m["id"] for m in client.get("/models").json()] == ["tiny"]
    assert not any((client.app.state.services.store.root / "tmp").iterdir())


def test_json_too_deep_for_the_parser_is_422(client, tmp_path):
    r = _upload(client, tiny_model(tmp_path / "m"), raw=_nested(90_000).encode())
    assert r.status_code == 422 and "nested more than" in r.json()["detail"][0]["msg"]


def test_sizes_within_the_bounds_upload(client, tmp_path):
    assert _upload(client, tiny_model(tmp_path / "m")).status_code == 201
