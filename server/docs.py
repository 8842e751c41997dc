"""The API's documentation, served by the service itself: works on a machine without internet.

- ``/docs`` (Swagger UI) and ``/redoc`` (ReDoc) load their scripts from ``/docs/assets``: the
  files of the ``fastapi-offline`` package (Swagger UI 5, which reads OpenAPI 3.1, and ReDoc),
  never a CDN; no web fonts, no online validator badge.
- :func:`error_examples` gives every documented 4xx/5xx the body this service sends for it, one
  example per status (401, 403 and 404 each their own, the 404 naming the route's resource), and
  the 422 the located ``ErrorOut`` that ``server.app`` sends, not FastAPI's default schema.
"""

from __future__ import annotations

from pathlib import Path

import fastapi_offline
from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from server.access import NO_HEADER, WRONG

ASSETS = Path(fastapi_offline.__file__).parent / "static"
ASSETS_URL = "/docs/assets"

WEBSOCKET = """
## WebSocket: `/maps/{map_id}/stream`

A robot fleet that asks every step keeps one connection open instead of one request per step.
Each text message is a `VelocitiesIn` batch, `{"agents": [{"position": [x, y], "goal": [x, y]}, ...]}`
(positions, goals in blocks; `tentative_velocity` in blocks per step); each is answered, in
order, with a `VelocitiesOut`: `{"velocities": [[vx, vy], ...], "status": [...], "rule": "learned",
"time": null, "period": null}`. A message may carry `"time"` (steps since the map's upload) for a
timed rule, each message its own moment, as in `POST /maps/{map_id}/velocities`.

A bad message (binary, larger than the body limit, not JSON, nested too deeply, not a
`VelocitiesIn`, too many agents) is answered with `{"error": <status>, "detail": ...}`
(415, 413 or 422, `detail` as in `ErrorOut`) and the stream goes on. An unknown map closes the
connection with code 4404. The stream needs no token. Python: `server.client.Client.stream`.

## Per-agent status

Every answer, REST or WebSocket, has one `status` per agent in request order; every status but
`ok` comes with velocity `[0, 0]`:

- `ok`: the rule answered;
- `at_goal`: the position is in the goal's block (the episode's arrival rule): stop;
- `off_map`: the position is outside the map rectangle `[0, W] × [0, H]` (blocks);
- `in_obstacle`: the position is not free: inside an obstacle inflated by the agent radius, or
  closer than the radius to the wall;
- `unreachable`: the goal is off the map or not free, or no collision-free path leads there.

Agents that send a `tentative_velocity` instead of a goal get only `ok`, `off_map` or `in_obstacle`.

## Timed rules

A model with a `period` (`GET /models`) is a timed rule: its answers follow the phase
`time mod period`. Requests give `time`, in simulation steps since the map's upload
(`MapOut.created`); left out, the service clock stands in, `(now − created) × steps_per_second`
(default 5 steps per second). Answers say the `time` and `period` used. A static rule ignores
the time. Exports of a timed rule need `time` (a snapshot of that phase), or `phases=N` for a
phase plan of its whole cycle (`schedule.json` and one folder per phase).

## Units

Lengths and positions are in blocks (one block is one unit square of the map grid), velocities
in blocks per simulation step, times in steps unless a field says seconds or milliseconds.
"""

# The pages may load only from this service: ReDoc's sidebar hard-codes a logo on a CDN, which
# this policy stops in the browser before any request leaves (the image hides itself on error).
CSP = ("default-src 'self'; script-src 'self' 'unsafe-inline' blob:; style-src 'self' 'unsafe-inline'; "
       "img-src 'self' data:; font-src 'self' data:; worker-src 'self' blob:; connect-src 'self'")

_RESOURCE = {"maps": "map", "models": "model", "jobs": "job"}
_ID = "3f9c2a1b7d4e5f60"
_FIXED = {
    401: (NO_HEADER, "no token (or the server has none configured)"),
    403: (WRONG, "the bearer token is not the server's"),
    413: ("request body larger than 8388608 bytes", "the body, or a size inside it, is over a limit"),
    429: ("at most 1 simulation(s) at a time per client without the admin token; wait for the running one",
          "this client's share is in use"),
    503: ("the simulation queue is full; try again later", "busy: retry later"),
    507: ("could not store the map: No space left on device (is the data volume full or read-only?)",
          "the data volume refused the write; nothing was kept"),
    501: ("unknown job kind 'xx'", "not implemented"),
}
_CONFLICT = {
    "/jobs": "1 job(s) running, the limit is 1; cancel one or wait",
    "/jobs/{job_id}": f"job {_ID} is succeeded; only a running job can be cancelled",
    "/jobs/{job_id}/resume": f"job {_ID} is running; only interrupted, failed or cancelled jobs resume",
}
_LOCATED = {
    "/maps": ("obstacles[3]", "corner (4.5, 2) is not on the block grid"),
    "/maps/{map_id}/velocities": ("agents[0]", "Value error, give exactly one of 'goal' and 'tentative_velocity'"),
    "/maps/{map_id}/simulations": ("runs", "Input should be greater than or equal to 1"),
    "/maps/{map_id}/trial": ("candidates", "unknown policy 'nope': 'baseline', 'expert' or a registered model id"),
    "/models": ("model.json", "'architecture' must be a JSON object"),
    "/jobs": ("validation", "must be kept apart from the training scenarios"),
}


def _example(path: str, code: int) -> tuple[dict, str] | None:
    if code == 404:
        what = _RESOURCE.get(path.strip("/").split("/")[0], "resource")
        return {"detail": f"no {what} {_ID!r}"}, f"no such {what}"
    if code == 409:
        return {"detail": _CONFLICT.get(path, "conflict")}, "the resource is not in a state that allows this"
    if code == 422:
        loc, msg = _LOCATED.get(path, ("agents[0].position", "Input should be a valid number"))
        return {"detail": [{"loc": loc, "msg": msg}]}, "invalid request: located problems"
    if code in _FIXED:
        text, description = _FIXED[code]
        return {"detail": text}, description
    return None


def error_examples(schema: dict) -> dict:
    """``schema`` with one true example per error status and ``ErrorOut`` as every 422's body."""
    error_ref = {"$ref": "#/components/schemas/ErrorOut"}
    for path, operations in schema.get("paths", {}).items():
        for operation in operations.values():
            for code, response in operation.get("responses", {}).items():
                found = _example(path, int(code)) if code.isdigit() and int(code) >= 400 else None
                if found is None:
                    continue
                example, description = found
                response["description"] = description
                response["content"] = {"application/json": {"schema": error_ref, "example": example}}
    components = schema.get("components", {}).get("schemas", {})
    for unused in ("HTTPValidationError", "ValidationError"):
        components.pop(unused, None)
    return schema


def add_docs(app: FastAPI) -> None:
    """Serve ``/docs``, ``/redoc``, their assets and an OpenAPI schema with true error examples.

    The app must be created with ``docs_url=None, redoc_url=None`` (FastAPI's own pages use a CDN).
    """
    app.mount(ASSETS_URL, StaticFiles(directory=ASSETS), name="docs-assets")

    generate = app.openapi  # FastAPI's own (servers, root path, tags ...), then the examples

    def openapi() -> dict:
        if app.openapi_schema is None:
            app.openapi_schema = error_examples(generate())
        return app.openapi_schema

    app.openapi = openapi

    @app.get("/docs", include_in_schema=False)
    def swagger(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        page = get_swagger_ui_html(openapi_url=root + app.openapi_url, title=f"{app.title} · Swagger UI",
                                   swagger_js_url=f"{root}{ASSETS_URL}/swagger-ui-bundle.js",
                                   swagger_css_url=f"{root}{ASSETS_URL}/swagger-ui.css",
                                   swagger_favicon_url=f"{root}{ASSETS_URL}/favicon.png",
                                   swagger_ui_parameters={"validatorUrl": None})
        page.headers["Content-Security-Policy"] = CSP
        return page

    @app.get("/redoc", include_in_schema=False)
    def redoc(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        page = get_redoc_html(openapi_url=root + app.openapi_url, title=f"{app.title} · ReDoc",
                              redoc_js_url=f"{root}{ASSETS_URL}/redoc.standalone.js",
                              redoc_favicon_url=f"{root}{ASSETS_URL}/favicon.png", with_google_fonts=False)
        page.headers["Content-Security-Policy"] = CSP
        return page
