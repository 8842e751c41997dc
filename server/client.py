"""A small client of a running service, for the viewer: list models, fetch a map, ask for velocities.

Standard library only (``urllib``), so the viewer needs nothing beyond the package. A map the
service holds answers velocity queries with its own rule (the hidden states of the model it was
uploaded with): :class:`ServicePolicy` puts that behind the common policy interface, so the
viewer's agents ask the environment's compute node every step, as a robot would.
"""

from __future__ import annotations

import json
import os
import urllib.error
import urllib.request
from collections.abc import Callable

import numpy as np
import torch

from sim.world import World


class ServiceError(RuntimeError):
    """A request to the service failed; the message names the route and the service's reason."""


class ServiceClient:
    """JSON over HTTP to one service.

    Args:
        base_url: e.g. ``http://127.0.0.1:8000``.
        token: bearer token for admin routes (map uploads); default ``$TRAFFIC_RULES_API_TOKEN``.
        timeout: seconds per request.
    """

    def __init__(self, base_url: str, token: str | None = None, timeout: float = 10.0):
        self.base_url = base_url.rstrip("/")
        self.token = token if token is not None else os.environ.get("TRAFFIC_RULES_API_TOKEN")
        self.timeout = timeout

    def _request(self, method: str, route: str, body: dict | None = None, admin: bool = False):
        headers = {"Content-Type": "application/json"}
        if admin:
            if not self.token:
                raise ServiceError(f"{method} {route} is an admin route: set TRAFFIC_RULES_API_TOKEN")
            headers["Authorization"] = f"Bearer {self.token}"
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base_url + route, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as resp:
                return json.loads(resp.read())
        except urllib.error.HTTPError as err:
            raise ServiceError(f"{method} {route}: {err.code} {err.read().decode(errors='replace')[:300]}") from None
        except (urllib.error.URLError, OSError) as err:
            raise ServiceError(f"{method} {route}: cannot reach {self.base_url} ({err})") from None

    def models(self) -> list[dict]:
        """``GET /models``: the registered models (``id``, ``name``, ``meta``, ...)."""
        return self._request("GET", "/models")

    def map(self, map_id: str) -> dict:
        """``GET /maps/{id}``: the stored map row with its validated JSON under ``"map"``."""
        return self._request("GET", f"/maps/{map_id}")

    def upload(self, spec: dict, model_id: str | None) -> dict:
        """``POST /maps`` (admin): validate and store a map, hidden states from ``model_id``."""
        return self._request("POST", "/maps", {"map": spec, "model": model_id}, admin=True)

    def velocities(self, map_id: str, positions: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """``POST /maps/{id}/velocities`` for agents with goals.

        Shapes:
            positions, goals: [N, 2] -> [N, 2] float64
        """
        agents = [{"position": p, "goal": g} for p, g in zip(positions.tolist(), goals.tolist())]
        out = self._request("POST", f"/maps/{map_id}/velocities", {"agents": agents})
        return np.asarray(out["velocities"], dtype=np.float64).reshape(-1, 2)


class ServicePolicy:
    """The rule of a map held by the service, behind the policy interface (one request per call)."""

    def __init__(self, world: World, client: ServiceClient, map_id: str, name: str = "service"):
        self.world, self.client, self.map_id, self.name = world, client, map_id, name

    def __call__(self, positions: torch.Tensor, goal_ids: torch.Tensor) -> torch.Tensor:
        """Shapes: positions [..., 2], goal_ids [...] -> [..., 2] float64."""
        flat = positions.reshape(-1, 2).numpy()
        goals = self.world.goals[goal_ids.reshape(-1)].numpy()
        v = self.client.velocities(self.map_id, flat, goals)
        return torch.from_numpy(v).reshape(positions.shape)


def service_policies(client: ServiceClient, known: dict[tuple[str, str], str] | None = None) -> dict[str, Callable]:
    """One policy factory per model the service lists, named ``service:<model id>``.

    Binding one to a world uploads the world's map with that model once (an admin route) and
    then queries it; ``known`` maps ``(map_key(spec), model id)`` to a map id already there
    (``--map``), which is used instead of uploading.
    """
    uploaded = dict(known or {})

    def factory_for(model_id: str) -> Callable[[World], ServicePolicy]:
        def factory(world: World) -> ServicePolicy:
            key = (map_key(world.spec.to_dict()), model_id)
            if key not in uploaded:
                uploaded[key] = client.upload(world.spec.to_dict(), model_id)["id"]
            return ServicePolicy(world, client, uploaded[key], name=f"service:{model_id}")
        return factory

    return {f"service:{row['id']}": factory_for(row["id"]) for row in client.models()}


def map_key(spec: dict) -> str:
    """What a velocity answer depends on besides the model: the map and the agent parameters."""
    agent = spec.get("agent") or {}
    return json.dumps([spec["width"], spec["height"], spec["obstacles"], agent.get("radius"), agent.get("v_max")])
