"""Maps: validate, build blocks, compute and store hidden states; answer rules and velocity queries.

A stored map is its validated JSON (a row) plus ``h^K`` per free block (``hidden.npy``), computed
once at upload with the map's model. Queries run on an in-memory LRU cache of loaded maps (world
and the :class:`~model.LearnedPolicy` built from the stored hidden states), so a query costs one
batched SP lookup and one RFU pass (:meth:`LearnedPolicy.rule <model.LearnedPolicy.rule>`).

SP answers any goal at the same cost (DESIGN §11: every robot may have its own goal): it comes
from the map's :class:`~sim.paths.PairRouter` (all-pairs vertex distances plus what each
start and goal sees), which a background thread builds once per loaded map, right after the
upload's 201 or the cache miss; nothing is registered per goal, so queries share no mutable
state and take no lock. A query that arrives while its map is still being prepared waits for
it, at most ``route_wait_s`` (503 beyond, and at once when ``_MAX_WAITING`` queries already wait).

Without a learned model (none registered) the rule is the baseline: ``v = clamp(v̄)``; every
response says which rule answered (``"rule": "baseline"``).

A timed rule (DESIGN §12) answers at a step since the map's epoch, its upload (the row's
``created``): the request's ``time``, else the service clock, ``(now − epoch) × steps_per_second``
(:meth:`MapService.step_of`). A static rule ignores the step.
"""

from __future__ import annotations

import math
import secrets
import threading
import time
from collections import OrderedDict
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch

from model import LearnedPolicy, heading_responses
from server.errors import Busy, Invalid, NotFound
import server.services.agents as agents
import server.services.obstacles as obstacles
from server.services.models import ModelRegistry
from server.settings import Settings
from server.store import Store, now
from sim.maps import MapError, Scenario, parse
from sim.paths import PairRouter
from sim.world import World, clamp_speed

# Queries that may wait at once for maps still being prepared: each holds a worker thread, and
# /health and every other sync route share those threads.
_MAX_WAITING = 8

@dataclass
class LoadedMap:
    """A map ready for queries; nothing in it changes after construction, so queries need no lock.

    ``policy`` is the map's learned rule, None where the map has no model (the baseline answers).
    ``router`` is SP for any goal, being built in the background (``MapService._prepare``).
    ``epoch`` is the upload time (Unix seconds): step 0 of a timed rule's clock.
    """

    id: str
    spec: object
    world: World
    policy: LearnedPolicy | None
    model_id: str | None
    router: Future
    epoch: float

    @property
    def rule(self) -> str:
        return "baseline" if self.policy is None else "learned"

    @property
    def period(self) -> int | None:
        """The timed rule's cycle in steps; None for a static rule or the baseline."""
        return None if self.policy is None else self.policy.net.config.period


class Rules(NamedTuple):
    """A rule read as a field (:meth:`MapService.rules`): centres [B, 2], velocities [B, 4, 2]."""

    map: LoadedMap
    model_id: str | None
    centres: np.ndarray
    velocities: np.ndarray
    time: float | None
    period: int | None


def _world(spec, radius: float, v_max: float) -> World:
    return World.for_scenario(spec) if isinstance(spec, Scenario) else World.build(spec, radius, v_max)


class MapService:
    """Stored maps and the LRU cache of loaded ones (per process: each worker loads a map it is
    asked for from the shared row and ``hidden.npy``, and drops it once the row is gone)."""

    def __init__(self, store: Store, models: ModelRegistry, settings: Settings):
        self.store, self.models, self.settings = store, models, settings
        self._cache: OrderedDict[str, LoadedMap] = OrderedDict()
        self._cache_lock = threading.Lock()
        # One thread prepares maps (all-pairs distances: ~0.3-1.5 s for 64×64 on two cores), one
        # map after another, off every request; its compiled kernels release the GIL.
        self._prepare = ThreadPoolExecutor(1, thread_name_prefix="map-routes")
        self._waiting = threading.BoundedSemaphore(_MAX_WAITING)

    # Rows -------------------------------------------------------------------------------------

    def create(self, data: dict, model_id: str | None) -> dict:
        """Validate, build, compute and store; returns the new row.

        Raises:
            Invalid: the map's located errors, or an unknown model.
        """
        try:
            spec = parse(data, self.settings.map_limits())
        except MapError as err:
            raise Invalid(err.errors) from None
        spec = obstacles.merged(spec)
        if model_id is not None and self.store.get("models", model_id) is None:
            raise Invalid([("model", f"no model {model_id!r} is registered")])
        model_id = model_id or self.models.default_id()
        net = self.models.net(model_id) if model_id else None
        if isinstance(spec, Scenario):
            radius, v_max = spec.agent.radius, spec.agent.v_max
            if model_id:
                self._check_agent(spec, model_id)
        elif model_id:
            agent = self.models.get(model_id)["meta"]["agent"]
            radius, v_max = agent["radius"], agent["v_max"]
        else:
            radius, v_max = self.settings.default_agent_radius, self.settings.default_agent_v_max
        # The same validated map with the same model is the same stored map: answer its row
        # instead of adding a copy (an editor re-uploading an unchanged map, a script re-run).
        same = self.store.list("maps", spec=spec.to_dict(), model_id=model_id)
        if same:
            return {**same[0], "reused": True}
        world = _world(spec, radius, v_max)
        map_id = secrets.token_hex(8)
        policy, ms = None, None
        if net is not None:
            start = time.perf_counter()
            policy = LearnedPolicy(world, net)
            ms = (time.perf_counter() - start) * 1e3
        row = {"id": map_id, "name": spec.name, "kind": "scenario" if isinstance(spec, Scenario) else "map",
               "spec": spec.to_dict(), "model_id": model_id, "radius": radius, "v_max": v_max,
               "blocks": world.grid.count, "hidden_state_ms": ms, "created": now()}
        try:
            if policy is not None:
                self.store.write_hidden(map_id, policy.hidden.numpy())
            self.store.insert("maps", row)
        except BaseException:
            self.store.remove_dir(self.store.map_dir(map_id))  # no half-made map: no row, so no files
            raise
        self._remember(LoadedMap(map_id, spec, world, policy, model_id, self._prepare.submit(world.graph.pair_router),
                                 row["created"]))
        return row

    def _check_agent(self, spec: Scenario, model_id: str) -> None:
        """422 unless the scenario's agents are those the model was trained for.

        A rule learned for one radius and speed answers nonsense for others (its inputs are
        velocities and offsets in blocks), so a mismatch is refused rather than served.
        """
        agent = self.models.get(model_id)["meta"]["agent"]
        errors = [(f"agent.{key}", f"the scenario's {key} {getattr(spec.agent, key):g} differs from model "
                                   f"{model_id!r}'s {key} {agent[key]:g}")
                  for key in ("radius", "v_max") if not math.isclose(getattr(spec.agent, key), agent[key],
                                                                       rel_tol=1e-9, abs_tol=1e-12)]
        if errors:
            raise Invalid(errors)

    def list(self) -> list[dict]:
        return self.store.list("maps")

    def get(self, map_id: str) -> dict:
        row = self.store.get("maps", map_id)
        if row is None:
            raise NotFound(f"no map {map_id!r}")
        return row

    def delete(self, map_id: str) -> None:
        if not self.store.delete("maps", map_id):
            raise NotFound(f"no map {map_id!r}")
        with self._cache_lock:
            self._cache.pop(map_id, None)
        self.store.remove_dir(self.store.map_dir(map_id))

    # Cache ------------------------------------------------------------------------------------

    def _remember(self, loaded: LoadedMap) -> None:
        with self._cache_lock:
            self._cache[loaded.id] = loaded
            self._cache.move_to_end(loaded.id)
            while len(self._cache) > self.settings.map_cache_size:
                self._cache.popitem(last=False)

    def loaded(self, map_id: str) -> LoadedMap:
        """The map ready for queries, from the cache or rebuilt from its row and hidden-state file."""
        with self._cache_lock:
            hit = self._cache.get(map_id)
            if hit is not None:
                self._cache.move_to_end(map_id)
        if hit is not None:
            # Another worker (or node) may have deleted it: the row decides, not this process's cache
            # (one primary-key lookup; ids are never reused, so a present row is this very map).
            if self.store.exists("maps", map_id):
                return hit
            with self._cache_lock:
                self._cache.pop(map_id, None)
        row = self.get(map_id)
        spec = parse(row["spec"])  # stored specs were validated at upload; default limits accept them
        world = _world(spec, row["radius"], row["v_max"])
        policy = None
        if row["model_id"]:
            hidden = torch.from_numpy(self.store.read_hidden(map_id))
            policy = LearnedPolicy(world, self.models.net(row["model_id"]), hidden=hidden)
        loaded = LoadedMap(map_id, spec, world, policy, row["model_id"], self._prepare.submit(world.graph.pair_router),
                           row["created"])
        self._remember(loaded)
        return loaded

    def close(self) -> None:
        """Stop preparing maps (the app's shutdown); a build under way finishes in its thread."""
        self._prepare.shutdown(wait=False, cancel_futures=True)

    def router(self, m: LoadedMap) -> PairRouter:
        """The map's SP for any goal, waiting for its preparation at most ``route_wait_s``.

        Raises:
            Busy: (503) still being prepared after the wait, or too many queries already waiting.
        """
        if m.router.done():
            return m.router.result()
        if not self._waiting.acquire(blocking=False):
            raise Busy(f"map {m.id!r} is still being prepared for queries; retry in a second")
        try:
            return m.router.result(timeout=self.settings.route_wait_s)
        except TimeoutError:
            raise Busy(f"map {m.id!r} is still being prepared for queries (longer than "
                       f"{self.settings.route_wait_s:g} s); retry shortly") from None
        finally:
            self._waiting.release()

    # Queries ----------------------------------------------------------------------------------

    def clock_step(self, m: LoadedMap) -> float:
        """The service clock in steps of map ``m``: ``(now − epoch) × steps_per_second``.

        Never below 0: the nodes sharing a registry may disagree on the time by a little.
        """
        return max(0.0, (now() - m.epoch) * self.settings.steps_per_second)

    def step_of(self, m: LoadedMap, time: float | None, timed: bool | None = None) -> float | None:
        """The step a request is answered at: its ``time``, else the clock's for a timed rule.

        ``timed``: whether the rule asked is (default: the map's own rule). None means no time: a
        static rule asked without one, which reads no clock (the velocity route's hot path).
        """
        if time is not None:
            return float(time)
        timed = m.period is not None if timed is None else timed
        return self.clock_step(m) if timed else None

    @staticmethod
    def _rule(m: LoadedMap, positions: torch.Tensor, v_bar: torch.Tensor,
              block: torch.Tensor | None = None, step: float | None = None) -> torch.Tensor:
        """The map's learned rule, or ``clamp(v̄)`` for the baseline. Shapes: [..., 2] -> [..., 2] float64."""
        if m.policy is None:
            return clamp_speed(v_bar, m.world.v_max)
        return m.policy.rule(positions, v_bar, block, step=step)

    def rules(self, map_id: str, policy: str | None = None, time: float | None = None) -> Rules:
        """Rule response per block to the four unit headings at the block centre.

        Args:
            policy: whose rule: None for the map's own (its model, else the baseline),
                ``baseline`` (``clamp(v̄)``) or a registered model id (its hidden states are
                computed for this map on the fly, as at upload). The expert has no such field.
            time: the step to read a timed rule at (:meth:`step_of`); a static rule ignores it.

        Returns:
            :class:`Rules`: the loaded map, the model id answering or None for the baseline,
            centres [B, 2], velocities [B, 4, 2] for headings E, N, W, S, the step used and the
            rule's period (None: static).

        Raises:
            Invalid: ``expert``, an unknown policy, or a model trained for other agents.
        """
        m = self.loaded(map_id)
        if policy is None or policy == m.model_id:
            learned, model_id = m.policy, m.model_id
        elif policy == "baseline":
            learned, model_id = None, None
        elif policy == "expert":
            raise Invalid([("policy", "the expert follows road rules toward each agent's goal; it has no "
                                      "v̄ → v rule to draw per block")])
        else:
            if self.models.lookup(policy) is None:
                raise Invalid([("policy", f"unknown policy {policy!r}: 'baseline' or a registered model id")])
            if isinstance(m.spec, Scenario):
                self._check_agent(m.spec, policy)
            # A loaded map is never mutated (goals are not registered), so no lock is needed.
            learned, model_id = LearnedPolicy(m.world, self.models.net(policy)), policy
        step = self.step_of(m, time, timed=learned is not None and learned.timed)
        centres, v = heading_responses(m.world, learned, step=step)
        period = None if learned is None else learned.net.config.period
        return Rules(m, model_id, centres.numpy(), v.numpy(), step, period)

    def query(self, m: LoadedMap, positions: np.ndarray, goals: np.ndarray, tentative: np.ndarray,
              has_goal: np.ndarray, step: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Velocities and statuses of a batch of agents, all at once (``server.services.agents``).

        Only ``ok`` agents reach SP and the rule; every other agent gets ``[0, 0]``. Goals are not
        registered anywhere: SP for a new goal costs what it costs for a known one.

        Args:
            positions: [N, 2]; goals, tentative: [N, 2] (rows of the other form are ignored);
            has_goal: [N] bool, True where the agent gave a goal (v̄ = SP(x, g)), else its v̄.
            step: the moment of the whole batch (:meth:`step_of`); a timed rule without one is
                read at the service clock.

        Returns:
            (velocities [N, 2] float64, status codes [N] int64, indices into ``agents.STATUSES``).
        """
        step = self.step_of(m, step)  # callers that did not resolve it (None) get the clock's, as the routes do
        status = agents.position_status(m.world, positions, goals, has_goal)
        out = np.zeros((len(positions), 2), dtype=np.float64)
        ask = np.flatnonzero((status == agents.OK) & has_goal)
        if len(ask):
            router = self.router(m)
            v_bar = router.sp(torch.from_numpy(positions[ask]), torch.from_numpy(goals[ask]), m.world.v_max)
            # SP is zero exactly where SD is 0 or inf (sim.paths); SD = 0 would be at_goal.
            stuck = ~v_bar.any(-1).numpy()
            status[ask[stuck]] = agents.UNREACHABLE
        moving = np.flatnonzero(status == agents.OK)
        if len(moving):
            v_all = clamp_speed(torch.from_numpy(tentative[moving]), m.world.v_max)
            if len(ask):
                v_all[np.isin(moving, ask)] = v_bar[~stuck]
            out[moving] = self._rule(m, torch.from_numpy(positions[moving]), v_all, step=step).numpy()
        return out, status

    def velocities(self, m: LoadedMap, positions: np.ndarray, goals: np.ndarray, tentative: np.ndarray,
                   has_goal: np.ndarray, step: float | None = None) -> np.ndarray:
        """The velocities of :meth:`query` alone. Shapes: as there -> [N, 2] float64."""
        return self.query(m, positions, goals, tentative, has_goal, step)[0]
