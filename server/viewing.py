"""What the live viewer offers: its scenarios and policies, from disk and from a running service.

``traffic-rules view`` shows a :class:`Lineup` in :func:`server.viewer.serve`:

- scenarios: every file of ``scenarios/test``, ``scenarios/test_v1`` and ``scenarios/examples`` (labelled
  ``folder/stem``) and the one asked for;
- policies: the two rules, every shipped model (``models/*/``), the one asked for
  (:func:`model.policy_factory`) and, with a service, each of its models (``service:<id>``,
  :func:`service_policies`) and a map stored there (``service map <id>``), answered by its own
  rule through the service (:class:`server.client.Client`).

Paths are relative to the working directory, as the command's arguments are.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from model import PolicyError, policy_factory
from model.policies import PolicyFactory
from sim.maps import Scenario
from sim.world import World

if TYPE_CHECKING:
    from server.client import Client

SCENARIO_DIRS = (Path("scenarios/test"), Path("scenarios/test_v1"), Path("scenarios/examples"))
SHIPPED = Path("models")


class ViewError(Exception):
    """The service cannot give what was asked for; ``path`` (or None) names where, ``reason`` why."""

    def __init__(self, path: str | os.PathLike | None, reason: str):
        self.path, self.reason = path, reason
        super().__init__(reason if path is None else f"{path}: {reason}")


@dataclass
class Lineup:
    """The viewer's dropdowns (label -> scenario file or scenario, label -> policy factory) and
    the labels to start with (None: none yet)."""

    scenarios: dict[str, Path | Scenario]
    policies: dict[str, PolicyFactory]
    scenario: str | None
    policy: str | None


def scenario_files(dirs: list[Path]) -> dict[str, Path]:
    """Scenario files of each folder, labelled ``folder/stem``, sorted."""
    return {f"{d.name}/{p.stem}": p for d in dirs if d.is_dir() for p in sorted(d.glob("*.json"))}


def lineup(scenario: tuple[str, Scenario] | None, policy: str | None,
           warn: Callable[[str], None] = lambda text: None) -> Lineup:
    """Local scenarios and policies, starting with ``scenario`` (its path and spec) and ``policy``.

    Args:
        policy: a name for :func:`model.policy_factory`; a shipped model asked for by its
            directory keeps its dropdown label (``models/il`` is ``il``).
        warn: told about each shipped model that does not load (it is not offered).

    Raises:
        PolicyError: ``policy`` resolves to nothing.
    """
    scenarios: dict[str, Path | Scenario] = scenario_files(list(SCENARIO_DIRS))
    start = next(iter(scenarios), None)
    if scenario is not None:
        path, spec = scenario
        start = next((k for k, p in scenarios.items() if p.resolve() == Path(path).resolve()), path)
        scenarios[start] = spec
    policies = dict(policy_factory(p) for p in ("baseline", "expert"))
    shipped = {d.parent.resolve(): d.parent.name for d in sorted(SHIPPED.glob("*/model.json"))}
    for directory, label in shipped.items():
        try:
            policies[label] = policy_factory(f"{label}={directory}")[1]
        except PolicyError as err:
            warn(f"{err}; not offered")
    chosen = None
    if policy:
        name, factory = policy_factory(policy)
        target = policy.partition("=")[2] or policy
        chosen = name if name in policies else shipped.get(Path(target).resolve(), name)
        policies.setdefault(chosen, factory)
    return Lineup(scenarios, policies, start, chosen)


def add_service(lineup: Lineup, url: str, map_id: str | None) -> None:
    """Offer the models of the service at ``url`` and, with ``map_id``, the scenario stored there
    (then the one to start with, answered by its own rule unless a policy was asked for).

    Raises:
        ViewError: the service cannot be reached or refuses, or the map has no agent groups.
    """
    from server.client import Client, ServiceError
    from sim.maps import parse

    client = Client(url)
    try:
        row = client.map(map_id) if map_id else None
        known = {(map_key(row.map), row.model): row.id} if row and row.model else {}
        lineup.policies.update(service_policies(client, known))
    except ServiceError as err:
        raise ViewError(None, str(err)) from None
    if row is None:
        return
    if row.kind != "scenario":
        raise ViewError(url, f"map {map_id} has no agent groups; upload a scenario to view it")
    start = f"service/{row.name} ({row.id})"
    lineup.scenarios[start] = parse(row.map)
    label = f"service map {row.id}"

    def on_service_map(world, key=map_key(row.map), stored=row.id):
        if map_key(world.spec.to_dict()) != key:
            raise ValueError(f"{label} answers only on its own map (scenario {start!r})")
        return ServicePolicy(world, client, stored, name=label)

    lineup.policies[label] = on_service_map
    lineup.scenario = start
    lineup.policy = lineup.policy or label


class ServicePolicy:
    """The rule of a map held by the service, behind the policy interface: one
    ``POST /maps/{id}/velocities`` per step (``server.client.Client``), as a robot would ask.

    ``timed``: the episode's step is sent as the request's time, so a timed rule answers at the
    episode's phase, not the service clock's (a static rule ignores it). ``period`` is the
    rule's cycle as the last answer said (None: static, or not asked yet).
    """

    timed = True

    def __init__(self, world: World, client: Client, map_id: str, name: str = "service"):
        self.world, self.client, self.map_id, self.name = world, client, map_id, name
        self.period: int | None = None

    def __call__(self, positions: torch.Tensor, goal_ids: torch.Tensor, step: int | None = None) -> torch.Tensor:
        """Shapes: positions [..., 2], goal_ids [...] -> [..., 2] float64."""
        flat = positions.reshape(-1, 2).numpy()
        goals = self.world.goals[goal_ids.reshape(-1)].numpy()
        answer = self.client.velocities(self.map_id, flat, goals, time=step)
        self.period = answer.period
        return torch.from_numpy(answer.velocities).reshape(positions.shape)


def service_policies(client: Client, known: dict[tuple[str, str], str] | None = None) -> dict[str, PolicyFactory]:
    """One policy factory per model the service lists, named ``service:<model id>``.

    Binding one to a world uploads the world's map with that model once (an admin route) and
    then queries it; ``known`` maps ``(map_key(spec), model id)`` to a map id already there
    (``--map``), which is used instead of uploading.
    """
    uploaded = dict(known or {})

    def factory_for(model_id: str) -> PolicyFactory:
        def factory(world: World) -> ServicePolicy:
            key = (map_key(world.spec.to_dict()), model_id)
            if key not in uploaded:
                uploaded[key] = client.upload_map(world.spec.to_dict(), model_id).id
            return ServicePolicy(world, client, uploaded[key], name=f"service:{model_id}")
        return factory

    return {f"service:{m.id}": factory_for(m.id) for m in client.models()}


def map_key(spec: dict) -> str:
    """What a velocity answer depends on besides the model: the map and the agent parameters."""
    agent = spec.get("agent") or {}
    return json.dumps([spec["width"], spec["height"], spec["obstacles"], agent.get("radius"), agent.get("v_max")])
