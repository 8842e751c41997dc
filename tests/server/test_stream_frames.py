"""The velocity WebSocket answers every bad frame with an error and goes on; a client may leave early."""

import logging
import threading

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from tests.server.test_api import ADMIN, PLUS, make_settings

GOOD = {"agents": [{"position": [2.5, 0.5], "goal": [3.5, 5.5]}]}


@pytest.fixture
def app(tmp_path):
    return create_app(make_settings(tmp_path))


def _upload(client):
    r = client.post("/maps", json={"map": PLUS}, headers=ADMIN)
    assert r.status_code == 201, r.text
    return r.json()["id"]


@pytest.mark.parametrize("frame, status, words", [
    (("bytes", b'{"agents": []}'), 415, "binary"),
    (("text", "x" * 300_000), 413, "larger than"),
    (("text", "[" * 100_000 + "]" * 100_000), 422, "nested too deeply"),
    (("text", '{"agents": ' + "[" * 500 + "]" * 500 + "}"), 422, ""),
    (("text", "{not json"), 422, "not JSON"),
    (("text", "[1, 2]"), 422, ""),
    (("text", '{"agents": [{"position": [1, 1], "goal": [1, 1], "tentative_velocity": [0, 0]}]}'), 422, "exactly one"),
    (("text", '"just a string"'), 422, ""),
    (("text", "null"), 422, ""),
])
def test_every_bad_frame_gets_an_error_and_the_stream_goes_on(app, frame, status, words):
    with TestClient(app) as client:
        map_id = _upload(client)
        with client.websocket_connect(f"/maps/{map_id}/stream") as ws:
            ws.send_json(GOOD)
            first = ws.receive_json()
            kind, data = frame
            (ws.send_bytes if kind == "bytes" else ws.send_text)(data)
            err = ws.receive_json()
            assert err["error"] == status and words in str(err["detail"]), err
            ws.send_json(GOOD)
            assert ws.receive_json() == first


def _leaves_before_its_answer(app, done: threading.Event, raised: list):
    """The ASGI app as seen when the client has gone: sending an answer fails as uvicorn's does (OSError).

    uvicorn logs any exception but its own ClientDisconnected as "Exception in ASGI application";
    ``raised`` collects what the app let out.
    """
    async def wrapped(scope, receive, send):
        async def gone(message):
            if message["type"] == "websocket.send":
                raise OSError("the client went away")
            await send(message)
        try:
            await app(scope, receive, gone if scope["type"] == "websocket" else send)
        except Exception as err:
            raised.append(err)
            raise
        finally:
            if scope["type"] == "websocket":
                done.set()
    return wrapped


def test_a_client_that_leaves_before_its_answer_is_not_an_error(app, caplog):
    with TestClient(app) as client:
        map_id = _upload(client)
    done, raised = threading.Event(), []
    with caplog.at_level(logging.WARNING), TestClient(_leaves_before_its_answer(app, done, raised)) as client:
        with client.websocket_connect(f"/maps/{map_id}/stream") as ws:
            ws.send_json(GOOD)
            assert done.wait(30)  # the handler ended on its own, after its answer could not be sent
    assert raised == [] and not [r for r in caplog.records if r.levelno >= logging.ERROR]
