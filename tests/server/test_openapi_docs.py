"""The OpenAPI document is true (issue 15, item 7): each error status its own example, and the one
the service sends; the 422 body is ``ErrorOut``; every field described, with units; the WebSocket
and the statuses described; the docs pages reference nothing outside the service."""

import json
import re

import pytest

from server.schemas import ErrorOut
from tests.server.test_api import ADMIN, PLUS, client, make_settings, plus_id, settings  # noqa: F401 (fixtures)


@pytest.fixture
def schema(client):
    return client.get("/openapi.json").json()


def example(schema, path, method, code):
    return schema["paths"][path][method]["responses"][str(code)]["content"]["application/json"]["example"]


def test_every_error_status_has_its_own_true_example(client, schema):
    for path, operations in schema["paths"].items():
        for method, op in operations.items():
            for code, response in op["responses"].items():
                if int(code) >= 400:
                    body = response["content"]["application/json"]
                    assert body["schema"] == {"$ref": "#/components/schemas/ErrorOut"}, (path, method, code)
                    ErrorOut.model_validate(body["example"])
    path = "/maps/{map_id}"
    assert len({str(example(schema, path, "delete", c)) for c in (401, 403, 404)}) == 3
    # What the service sends is what the document shows.
    assert client.delete("/maps/3f9c2a1b7d4e5f60").json() == example(schema, path, "delete", 401)
    assert client.delete("/maps/3f9c2a1b7d4e5f60", headers={"Authorization": "Bearer x"}).json() == example(
        schema, path, "delete", 403)
    for route, method in (("/maps/{map_id}", "delete"), ("/models/{model_id}", "get"), ("/jobs/{job_id}", "get")):
        sent = client.request(method.upper(), route.replace(route[route.index("{"):], "3f9c2a1b7d4e5f60"),
                              headers=ADMIN)
        assert sent.status_code == 404 and sent.json() == example(schema, route, method, 404), route


def test_the_422_documented_is_the_422_sent(client, schema, plus_id, tmp_path):
    assert "HTTPValidationError" not in schema["components"]["schemas"]
    sent = client.post(f"/maps/{plus_id}/velocities", json={"agents": [{"position": [1, 1]}]})
    assert sent.status_code == 422
    assert sent.json() == example(schema, "/maps/{map_id}/velocities", "post", 422)
    sent = client.post(f"/maps/{plus_id}/simulations", json={"runs": 0})
    assert sent.json() == example(schema, "/maps/{map_id}/simulations", "post", 422)
    bad = PLUS | {"obstacles": PLUS["obstacles"][:3] + [[4.5, 2, 5, 3]]}
    sent = client.post("/maps", json={"map": bad}, headers=ADMIN).json()
    assert example(schema, "/maps", "post", 422)["detail"][0] in sent["detail"]
    (tmp_path / "train").mkdir()
    (tmp_path / "train" / "plus.json").write_text(json.dumps(PLUS))
    sent = client.post("/jobs", json={"kind": "rl", "validation": "train", "scenarios": "train"}, headers=ADMIN)
    assert sent.status_code == 422 and sent.json() == example(schema, "/jobs", "post", 422)
    weights = client.app.state.services.store.root / "models" / "tiny" / "model.safetensors"
    sent = client.post("/models", files={"weights": weights.read_bytes(), "sidecar": b'{"format_version": 1}'},
                       headers=ADMIN)
    assert sent.status_code == 422 and sent.json() == example(schema, "/models", "post", 422)


def test_every_field_is_described_and_lengths_and_speeds_carry_units(schema):
    components = schema["components"]["schemas"]
    for name, component in components.items():
        for field, prop in component.get("properties", {}).items():
            assert prop.get("description"), f"{name}.{field} has no description"
    units = {("AgentIn", "position"): "blocks", ("AgentIn", "goal"): "blocks",
             ("AgentIn", "tentative_velocity"): "blocks per step", ("VelocitiesOut", "velocities"): "blocks per step",
             ("MapOut", "width"): "blocks", ("MapOut", "radius"): "blocks", ("MapOut", "v_max"): "blocks per step",
             ("RulesOut", "v_max"): "blocks per step", ("BlockRule", "centre"): "blocks",
             ("BlockRule", "velocities"): "blocks per step", ("TrajectoryOut", "positions"): "blocks",
             ("SimulationIn", "steps"): "steps", ("MapOut", "hidden_state_ms"): "milliseconds",
             ("SimulationOut", "wall_s"): "seconds", ("VelocitiesIn", "time"): "steps",
             ("VelocitiesOut", "time"): "step", ("VelocitiesOut", "period"): "steps", ("RulesOut", "time"): "step",
             ("RulesOut", "period"): "steps", ("ModelOut", "period"): "steps"}
    for (name, field), unit in units.items():
        assert unit in components[name]["properties"][field]["description"], (name, field)


def test_the_websocket_and_the_statuses_are_described_and_internal_notes_are_not(schema):
    text = schema["info"]["description"]
    assert "/maps/{map_id}/stream" in text and "4404" in text
    for status in ("ok", "at_goal", "off_map", "in_obstacle", "unreachable"):
        assert f"`{status}`" in text
    velocities = schema["paths"]["/maps/{map_id}/velocities"]["post"]["description"]
    assert "blocks per step" in velocities
    assert not re.search(r"dependency_overrides|threadpool|hot route|re-validated", velocities)


def test_the_docs_pages_reference_only_this_service(client):
    for path in ("/docs", "/redoc"):
        page = client.get(path)
        assert page.status_code == 200 and "default-src 'self'" in page.headers["content-security-policy"]
        assert not re.findall(r"(?:src|href)=[\"']?(?:https?:)?//", page.text), path
        for asset in re.findall(r"/docs/assets/[\w.-]+", page.text):
            assert client.get(asset).status_code == 200, asset
