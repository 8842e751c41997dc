"""FastAPI dependencies: the service container, admin auth, and lookups that raise 404/413/422."""

from __future__ import annotations

import asyncio
import json
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from fastapi import Depends, HTTPException, status
from fastapi.concurrency import run_in_threadpool
from pydantic import ValidationError
from starlette.requests import HTTPConnection
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.access import admin_refusal
from server.errors import Busy, Invalid, TooLarge, TooMany, Unsupported, format_loc
from server.jobs import JobManager
from server.schemas import VelocitiesIn
from server.services import MapService, ModelRegistry
from server.services.maps import LoadedMap
from server.settings import Settings, get_settings
from server.store import Store


@dataclass
class Services:
    """Everything a request may use; built once per app in its lifespan."""

    store: Store
    models: ModelRegistry
    maps: MapService
    jobs: JobManager
    pool: ThreadPoolExecutor  # simulations: CPU-bound, bounded, off the event loop
    pool_slots: threading.BoundedSemaphore  # queued + running simulations of this process; beyond it, 503
    # Simulations each caller without the token has queued or running, in every worker and node
    # (leases in the database): one client must not fill the queues and lock everyone else out.
    lease_s: float = 900.0

    async def in_pool(self, fn, *args, client: str | None = None, client_limit: int = 0):
        """Run ``fn(*args)`` in the simulation pool; 503 when the pool's queue is full.

        ``client`` (None for admins) may have at most ``client_limit`` calls queued or running; 429 beyond.
        """
        lease = None
        if client is not None:
            lease = await run_in_threadpool(self.store.take_lease, client, client_limit, self.lease_s)
            if lease is None:
                raise TooMany(f"at most {client_limit} simulation(s) at a time per client without the "
                              "admin token; wait for the running one")
        try:
            if not self.pool_slots.acquire(blocking=False):
                raise Busy("the simulation queue is full; try again later")
            try:
                return await asyncio.get_running_loop().run_in_executor(self.pool, fn, *args)
            finally:
                self.pool_slots.release()
        finally:
            if lease is not None:
                await run_in_threadpool(self.store.drop_lease, lease)


def get_services(connection: HTTPConnection) -> Services:
    return connection.app.state.services


_bearer = HTTPBearer(auto_error=False, description="the admin token (TRAFFIC_RULES_API_TOKEN)")


def require_admin(credentials: HTTPAuthorizationCredentials | None = Depends(_bearer),
                  settings: Settings = Depends(get_settings)) -> None:
    """Admin routes: 401 without a bearer token (or when none is configured), 403 with a wrong one.

    ``server.access.AdminGate`` has already refused such requests before their body was read;
    this check documents the scheme in OpenAPI and holds where the gate is not installed.
    """
    header = f"Bearer {credentials.credentials}" if credentials is not None else None
    refusal = admin_refusal(header, settings.api_token)
    if refusal is not None:
        code, reason = refusal
        raise HTTPException(code, reason, headers={"WWW-Authenticate": "Bearer"} if code == 401 else None)


def is_admin(credentials: HTTPAuthorizationCredentials | None = Depends(_bearer),
             settings: Settings = Depends(get_settings)) -> bool:
    """Whether the caller holds the admin token (open routes that show admins more)."""
    header = f"Bearer {credentials.credentials}" if credentials is not None else None
    return admin_refusal(header, settings.api_token) is None


def map_row(map_id: str, services: Services = Depends(get_services)) -> dict:
    return services.maps.get(map_id)


def loaded_map(map_id: str, services: Services = Depends(get_services)) -> LoadedMap:
    return services.maps.loaded(map_id)


def model_row(model_id: str, services: Services = Depends(get_services)) -> dict:
    return services.models.get(model_id)


def job_row(job_id: str, services: Services = Depends(get_services)) -> dict:
    return services.jobs.get(job_id)


def agent_arrays(body: VelocitiesIn, settings: Settings) -> tuple[np.ndarray, ...]:
    """``(positions, goals, tentative, has_goal)`` of a batch, after the per-request agent limit.

    Shapes: -> [N, 2], [N, 2], [N, 2], [N] bool (rows of the other form are zeros).
    """
    n = len(body.agents)
    if n > settings.max_agents_per_request:
        raise TooLarge([("agents", f"at most {settings.max_agents_per_request} agents per request, got {n}")])
    positions = np.array([a.position for a in body.agents], dtype=np.float64).reshape(n, 2)
    goals = np.array([a.goal or (0.0, 0.0) for a in body.agents], dtype=np.float64).reshape(n, 2)
    tentative = np.array([a.tentative_velocity or (0.0, 0.0) for a in body.agents], dtype=np.float64).reshape(n, 2)
    has_goal = np.array([a.goal is not None for a in body.agents], dtype=bool)
    return positions, goals, tentative, has_goal


def stream_batch(message: dict, settings: Settings) -> tuple[tuple[np.ndarray, ...], float | None]:
    """A WebSocket frame's batch, as :func:`agent_arrays`, and its ``time``; every bad frame is a ServiceError.

    Raises:
        Unsupported: a binary frame (the stream reads JSON text).
        TooLarge: a frame over ``max_body_bytes``, or too many agents.
        Invalid: not JSON, nested too deeply for the parser, or not a ``VelocitiesIn``.
    """
    text = message.get("text")
    if text is None:
        raise Unsupported("binary frames are not read: send each batch as a JSON text frame")
    if len(text) > settings.max_body_bytes:
        raise TooLarge(f"frame larger than {settings.max_body_bytes} bytes")
    try:
        data = json.loads(text)
    except ValueError as err:
        raise Invalid([("", f"not JSON: {err}")]) from None
    except RecursionError:  # the parser's own depth limit: refused before pydantic sees it
        raise Invalid([("", "not JSON this service reads: nested too deeply")]) from None
    try:
        body = VelocitiesIn.model_validate(data)
    except ValidationError as err:
        raise Invalid([(format_loc(e["loc"]), e["msg"]) for e in err.errors()]) from None
    return agent_arrays(body, settings), body.time
