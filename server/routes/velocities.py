"""Velocity queries: one batch per REST request, or a stream of batches over a WebSocket."""

import json

import numpy as np
from fastapi import APIRouter, Depends, Request, Response, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnected

from server.deps import Services, agent_arrays, get_services, stream_batch
from server.errors import ServiceError
from server.schemas import VelocitiesIn, VelocitiesOut, errors
import server.services.agents as agents
from server.services.maps import LoadedMap
from server.settings import Settings, get_settings

router = APIRouter(prefix="/maps", tags=["velocities"])


@router.post("/{map_id}/velocities", response_model=VelocitiesOut,
             responses=errors(404, 413, 422, 503))
def velocities(map_id: str, body: VelocitiesIn, request: Request) -> Response:
    """Velocities and statuses in request order: ``goal`` agents get SP + rule, ``tentative_velocity``
    agents the rule only; an agent whose status is not ``ok`` gets ``[0, 0]``.

    Positions and goals in blocks, velocities in blocks per step. For a robot that asks every
    step, the WebSocket ``/maps/{map_id}/stream`` answers the same batches on one connection.
    A 503 says the map, just uploaded or reloaded, is still being prepared for goal queries
    (about a second at 64×64); retry shortly (the Python client does).

    ``time`` is the moment of the whole batch, in steps since the map's upload; a timed rule
    answers at its phase (the service clock's step when omitted), a static one ignores it. The
    answer gives the step used (``time``) and the rule's ``period``.
    """
    # The hot route of the service, kept lean: no sub-dependencies (with dependency_overrides set,
    # FastAPI re-analyses each one per request, and runs each sync one in the threadpool), and the
    # response is encoded straight from the array, not re-validated agent by agent.
    services = get_services(request)
    batch = agent_arrays(body, services.maps.settings)
    m = services.maps.loaded(map_id)
    step = services.maps.step_of(m, body.time)
    return Response(json.dumps(_answer(m, step, *services.maps.query(m, *batch, step))),
                    media_type="application/json")


def _answer(m: LoadedMap, step: float | None, v: np.ndarray, status: np.ndarray) -> dict:
    return {"velocities": v.tolist(), "status": agents.names(status), "rule": m.rule, "time": step,
            "period": m.period}


async def _send(websocket: WebSocket, message: dict) -> bool:
    """Send unless the client has left; False then. Leaving before the answer is a client's right, not an error."""
    try:
        await websocket.send_json(message)
    except (WebSocketDisconnect, WebSocketDisconnected):
        return False
    return True


@router.websocket("/{map_id}/stream")
async def stream(websocket: WebSocket, map_id: str, services: Services = Depends(get_services),
                 settings: Settings = Depends(get_settings)) -> None:
    """Each message ``{"agents": [...], "time"?}`` is answered, in order, with ``{"velocities", "status",
    "rule", "time", "period"}`` (``time`` as for ``POST /maps/{map_id}/velocities``: each message is one moment).

    Any bad frame (binary, too large, not JSON, nested too deeply, wrong schema, too many agents)
    is answered with ``{"error": status, "detail": ...}`` and the stream goes on; an unknown map
    closes it with code 4404.
    """
    await websocket.accept()
    try:
        m = await run_in_threadpool(services.maps.loaded, map_id)
    except ServiceError as err:
        await websocket.close(code=4000 + err.status, reason=str(err)[:120])
        return
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            return
        try:
            arrays, time = stream_batch(message, settings)
            step = services.maps.step_of(m, time)
            reply = _answer(m, step, *await run_in_threadpool(services.maps.query, m, *arrays, step))
        except ServiceError as err:
            reply = {"error": err.status, **err.body()}
        if not await _send(websocket, reply):
            return
