"""The Python client of the service, for robots and tools: REST and a WebSocket stream, typed, with retries.

    from server.client import Client

    with Client("http://127.0.0.1:8000") as service:          # token: $TRAFFIC_RULES_API_TOKEN
        m = service.upload_map(spec, model="il")             # admin: blocks and hidden states, once
        answer = service.velocities(m.id, positions, goals)  # [N, 2] blocks per step + status per agent
        answer = service.velocities(m.id, positions, goals, time=step)  # a timed rule, at the robot's step
        with service.stream(m.id) as stream:                 # one connection for a query every step
            answer = stream.query(positions, goals)

Standard library HTTP (``urllib``) and the ``websockets`` package the service already needs.
Answers are the service's own schemas (``server.schemas``: ``MapOut``, ``ModelOut``, ...) and
:class:`Velocities` (numpy arrays). Every refusal raises :class:`ServiceError` with the status and
the server's JSON ``detail``. Retries (:class:`Retry`): connection failures, 429 and 503 are tried
again with exponential backoff (``Retry-After`` honoured); no other 4xx ever is. A request that
may have reached the server is repeated only if it is a query (GET, DELETE, velocities,
simulations): a map upload or a job submission is not sent twice.
"""

from __future__ import annotations

import json
import os
import socket
import time
import urllib.error
import urllib.parse
import urllib.request
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
from pydantic import TypeAdapter

from server.schemas import JobOut, MapDetail, MapOut, ModelOut, RulesOut, SimulationOut

__all__ = ["Client", "ConnectionFailed", "Retry", "ServiceError", "StreamError", "Velocities", "VelocityStream",
           "agents_body"]

TOKEN_VARIABLE = "TRAFFIC_RULES_API_TOKEN"
TERMINAL = ("succeeded", "failed", "cancelled", "interrupted")


class ServiceError(RuntimeError):
    """The service refused a request, or could not be reached.

    Attributes:
        status: the HTTP status (or a WebSocket error frame's), None when no answer came.
        detail: the server's ``detail``: a message, or ``[{"loc": ..., "msg": ...}, ...]``.
        body: the whole JSON body the server sent (None when it sent none).
        route: ``"POST /maps"`` and the like.
    """

    def __init__(self, route: str, status: int | None, detail: Any, body: Any = None, hint: str = ""):
        self.route, self.status, self.detail, self.body = route, status, detail, body
        if isinstance(detail, list):
            text = "; ".join(f"{d.get('loc')}: {d.get('msg')}" if isinstance(d, dict) else str(d) for d in detail)
        else:
            text = str(detail)
        super().__init__(f"{route}: {status if status is not None else 'no answer'} {text}{hint}")


class ConnectionFailed(ServiceError):
    """No answer at all: the service is down or unreachable (after the retries)."""


class StreamError(ServiceError):
    """The stream answered one message with an error frame; the stream itself goes on."""


@dataclass(frozen=True)
class Retry:
    """When and how long to wait before trying again.

    Attributes:
        attempts: tries in all, the first included.
        backoff: seconds before the second try; each later wait doubles, up to ``max_delay``.
        statuses: answers that mean "not now" (the request was not done): retried.
    """

    attempts: int = 5
    backoff: float = 0.2
    max_delay: float = 5.0
    statuses: tuple[int, ...] = (429, 503)

    def delay(self, attempt: int, retry_after: str | None = None) -> float:
        if retry_after and retry_after.strip().isdigit():
            return min(float(retry_after), self.max_delay)
        return min(self.backoff * 2 ** attempt, self.max_delay)


@dataclass(frozen=True)
class Velocities:
    """An answer to a velocity query, in request order.

    Attributes:
        velocities: [N, 2] float64, blocks per step; ``[0, 0]`` where the status is not ``ok``.
        status: N of ``ok``, ``at_goal``, ``off_map``, ``in_obstacle``, ``unreachable``.
        rule: ``learned`` or ``baseline``.
        time: the step the rule answered at (None: a static rule asked without one).
        period: a timed rule's cycle in steps; None for a static rule.
    """

    velocities: np.ndarray
    status: list[str]
    rule: str
    time: float | None = None
    period: int | None = None

    @property
    def ok(self) -> np.ndarray:
        """[N] bool: where the rule answered."""
        return np.array([s == "ok" for s in self.status], dtype=bool)

    @classmethod
    def from_json(cls, data: dict) -> Velocities:
        v = np.asarray(data["velocities"], dtype=np.float64).reshape(-1, 2)
        return cls(velocities=v, status=list(data["status"]), rule=data["rule"], time=data.get("time"),
                   period=data.get("period"))


def agents_body(positions, goals=None, tentative=None, time: float | None = None) -> dict:
    """``{"agents": [...]}`` for agents with goals (SP + rule) or tentative velocities (rule only).

    Shapes: positions [N, 2] blocks; goals [N, 2] blocks or tentative [N, 2] blocks per step
    (exactly one of the two; a NaN row of ``goals`` means "use ``tentative`` for this agent").
    ``time``: the batch's moment in steps since the map's upload (a timed rule; else the service clock).
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if goals is None and tentative is None:
        raise ValueError("give goals, tentative velocities, or both (per agent, NaN rows of goals skipped)")
    goals = None if goals is None else np.asarray(goals, dtype=np.float64).reshape(-1, 2)
    tentative = None if tentative is None else np.asarray(tentative, dtype=np.float64).reshape(-1, 2)
    n = len(positions)
    # Whole-array checks and one tolist() each: per-row numpy calls cost 4 ms at 240 agents.
    has_goal = np.zeros(n, dtype=bool) if goals is None else ~np.isnan(goals).any(axis=1)
    if tentative is None and not has_goal.all():
        raise ValueError(f"agent {int(np.argmin(has_goal))} has neither a goal nor a tentative velocity")
    goal_rows = goals.tolist() if goals is not None else None
    tentative_rows = tentative.tolist() if tentative is not None else None
    body = {"agents": [{"position": p, "goal": goal_rows[i]} if has_goal[i] else
                       {"position": p, "tentative_velocity": tentative_rows[i]}
                       for i, p in enumerate(positions.tolist())]}
    return body if time is None else body | {"time": float(time)}


_MAPS = TypeAdapter(list[MapOut])
_MODELS = TypeAdapter(list[ModelOut])
_JOBS = TypeAdapter(list[JobOut])


class Client:
    """One service, over HTTP and WebSocket.

    Args:
        base_url: e.g. ``http://127.0.0.1:8000``.
        token: the admin token (uploads, deletes, training); default ``$TRAFFIC_RULES_API_TOKEN``.
            Open routes (queries, reads, simulations) need none.
        timeout: seconds per request.
        retry: the retry policy (``Retry(attempts=1)``: never retry).
    """

    def __init__(self, base_url: str, token: str | None = None, timeout: float = 30.0, retry: Retry = Retry()):
        self.base_url = base_url.rstrip("/")
        self.token = token if token is not None else os.environ.get(TOKEN_VARIABLE)
        self.timeout, self.retry = timeout, retry
        self._sleep: Callable[[float], None] = time.sleep

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc) -> None:
        return None

    # Transport ----------------------------------------------------------------------------------

    def request(self, method: str, route: str, body: dict | None = None, *, idempotent: bool | None = None,
                data: bytes | None = None, content_type: str = "application/json") -> Any:
        """One call with retries; returns the decoded JSON (None for an empty answer).

        Raises:
            ServiceError: the server refused (its status and JSON detail); ConnectionFailed when
                no answer came after the retries.
        """
        name = f"{method} {route}"
        if idempotent is None:
            idempotent = method in ("GET", "HEAD", "DELETE", "PUT")
        headers = {"Content-Type": content_type, "Accept": "application/json"}
        if self.token:
            headers["Authorization"] = f"Bearer {self.token}"
        payload = data if data is not None else (None if body is None else json.dumps(body).encode())
        for attempt in range(self.retry.attempts):
            last = attempt == self.retry.attempts - 1
            req = urllib.request.Request(self.base_url + route, data=payload, method=method, headers=headers)
            try:
                with urllib.request.urlopen(req, timeout=self.timeout) as resp:
                    raw = resp.read()
                return json.loads(raw) if raw else None
            except urllib.error.HTTPError as err:
                error = self._refusal(name, err)
                if err.code not in self.retry.statuses or last:
                    raise error from None
                self._sleep(self.retry.delay(attempt, err.headers.get("Retry-After")))
            except (urllib.error.URLError, OSError) as err:
                reason = getattr(err, "reason", err)
                # Refused or unresolvable: nothing was sent, so any request may go again; other
                # failures may come after the server got it, so only queries are repeated.
                unsent = isinstance(err, urllib.error.URLError) and isinstance(
                    reason, (ConnectionRefusedError, socket.gaierror))
                if last or not (unsent or idempotent):
                    raise ConnectionFailed(name, None, f"cannot reach {self.base_url} ({reason})") from None
                self._sleep(self.retry.delay(attempt))
        raise AssertionError("unreachable")

    def _refusal(self, name: str, err: urllib.error.HTTPError) -> ServiceError:
        raw = err.read().decode(errors="replace")
        try:
            body = json.loads(raw)
        except ValueError:
            body = None
        detail = body.get("detail", body) if isinstance(body, dict) else (raw[:300] or err.reason)
        hint = f" (set {TOKEN_VARIABLE} or pass token=)" if err.code == 401 and not self.token else ""
        return ServiceError(name, err.code, detail, body, hint)

    # Reads ----------------------------------------------------------------------------------------

    def health(self) -> dict:
        """``GET /health``: ``{"status": "ok", "maps", "models", "default_model"}``."""
        return self.request("GET", "/health")

    def models(self) -> list[ModelOut]:
        return _MODELS.validate_python(self.request("GET", "/models"))

    def model(self, model_id: str) -> ModelOut:
        return ModelOut.model_validate(self.request("GET", f"/models/{_q(model_id)}"))

    def maps(self) -> list[MapOut]:
        return _MAPS.validate_python(self.request("GET", "/maps"))

    def map(self, map_id: str) -> MapDetail:
        """``GET /maps/{id}``: the stored map with its validated JSON under ``.map``."""
        return MapDetail.model_validate(self.request("GET", f"/maps/{_q(map_id)}"))

    def rules(self, map_id: str, time: float | None = None, policy: str | None = None) -> RulesOut:
        """``GET /maps/{id}/rules``: the rule's velocity per free block for headings E, N, W, S (at ``time``)."""
        query = urllib.parse.urlencode({k: v for k, v in (("time", time), ("policy", policy)) if v is not None})
        return RulesOut.model_validate(self.request("GET", f"/maps/{_q(map_id)}/rules{'?' if query else ''}{query}"))

    # Maps and queries -------------------------------------------------------------------------------

    def upload_map(self, spec: dict, model: str | None = None) -> MapOut:
        """``POST /maps`` (admin): validate and store a map or scenario, hidden states from ``model``."""
        return MapOut.model_validate(self.request("POST", "/maps", {"map": spec, "model": model}))

    def delete_map(self, map_id: str) -> None:
        """``DELETE /maps/{id}`` (admin)."""
        self.request("DELETE", f"/maps/{_q(map_id)}")

    def velocities(self, map_id: str, positions, goals=None, tentative=None, time: float | None = None) -> Velocities:
        """``POST /maps/{id}/velocities``: the rule's velocity for each agent (see :func:`agents_body`).

        Shapes: positions, goals, tentative [N, 2] -> Velocities with velocities [N, 2].
        """
        body = agents_body(positions, goals, tentative, time)
        return Velocities.from_json(self.request("POST", f"/maps/{_q(map_id)}/velocities", body, idempotent=True))

    def simulate(self, map_id: str, policy: str = "baseline", runs: int = 1, seed: int = 0,
                 steps: int | None = None) -> SimulationOut:
        """``POST /maps/{id}/simulations``: roll the stored scenario out server-side (one at a time without the token)."""
        body = {"policy": policy, "runs": runs, "seed": seed, "steps": steps}
        return SimulationOut.model_validate(self.request("POST", f"/maps/{_q(map_id)}/simulations", body,
                                                         idempotent=True))

    def stream(self, map_id: str) -> VelocityStream:
        """A WebSocket on ``/maps/{id}/stream``: one connection for many queries (use it as a context manager)."""
        return VelocityStream(self, map_id)

    # Models and jobs ----------------------------------------------------------------------------------

    def upload_model(self, weights: bytes | Path, sidecar: bytes | Path, name: str = "") -> ModelOut:
        """``POST /models`` (admin): a ``model.safetensors`` and its ``model.json``, as bytes or paths."""
        files = {"weights": _bytes(weights), "sidecar": _bytes(sidecar)}
        boundary = uuid.uuid4().hex
        parts = [f'--{boundary}\r\nContent-Disposition: form-data; name="{k}"; filename="{k}"\r\n'
                 f"Content-Type: application/octet-stream\r\n\r\n".encode() + v + b"\r\n" for k, v in files.items()]
        parts.append(f'--{boundary}\r\nContent-Disposition: form-data; name="name"\r\n\r\n{name}\r\n'.encode())
        data = b"".join(parts) + f"--{boundary}--\r\n".encode()
        return ModelOut.model_validate(self.request("POST", "/models", data=data,
                                                    content_type=f"multipart/form-data; boundary={boundary}"))

    def jobs(self) -> list[JobOut]:
        return _JOBS.validate_python(self.request("GET", "/jobs"))

    def job(self, job_id: str) -> JobOut:
        return JobOut.model_validate(self.request("GET", f"/jobs/{_q(job_id)}"))

    def submit_job(self, kind: str, config: dict | None = None, scenarios: str | None = None,
                   validation: str | None = None) -> JobOut:
        """``POST /jobs`` (admin): start an ``il`` or ``rl`` training run; folders below the server's scenarios root."""
        body = {"kind": kind, "config": config or {}, "scenarios": scenarios, "validation": validation}
        return JobOut.model_validate(self.request("POST", "/jobs", {k: v for k, v in body.items() if v is not None}))

    def cancel_job(self, job_id: str) -> JobOut:
        return JobOut.model_validate(self.request("DELETE", f"/jobs/{_q(job_id)}"))

    def resume_job(self, job_id: str) -> JobOut:
        return JobOut.model_validate(self.request("POST", f"/jobs/{_q(job_id)}/resume"))

    def wait_job(self, job_id: str, poll: float = 1.0, timeout: float | None = None) -> JobOut:
        """Poll ``GET /jobs/{id}`` until the job is over; TimeoutError after ``timeout`` seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while (job := self.job(job_id)).state not in TERMINAL:
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job.state} after {timeout} s")
            self._sleep(poll)
        return job


def _q(part: str) -> str:
    return urllib.parse.quote(part, safe="")


def _bytes(value: bytes | Path) -> bytes:
    return value if isinstance(value, bytes) else Path(value).read_bytes()


class VelocityStream:
    """Velocity queries over one WebSocket (``/maps/{id}/stream``), answered in order.

    Connects on first use (or ``with``). A connection that fails or drops is opened again with
    the client's retry policy and the query sent again: a query changes nothing on the server.
    An error frame (e.g. a NaN position: 422) raises :class:`StreamError`; the stream goes on.
    """

    def __init__(self, client: Client, map_id: str):
        self.client, self.map_id = client, map_id
        scheme, rest = client.base_url.split("://", 1)
        self.url = f"{'wss' if scheme == 'https' else 'ws'}://{rest}/maps/{_q(map_id)}/stream"
        self._ws = None

    def __enter__(self) -> VelocityStream:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def connect(self) -> None:
        from websockets.sync.client import connect

        if self._ws is None:
            self._ws = connect(self.url, open_timeout=self.client.timeout, max_size=None)

    def close(self) -> None:
        if self._ws is not None:
            self._ws.close()
            self._ws = None

    def query(self, positions, goals=None, tentative=None, time: float | None = None) -> Velocities:
        """One batch, as :meth:`Client.velocities` (at ``time``). Shapes: [N, 2] -> Velocities of [N, 2]."""
        return self.send(agents_body(positions, goals, tentative, time))

    def send(self, message: dict) -> Velocities:
        """One raw ``VelocitiesIn`` message; its answer."""
        from websockets.exceptions import ConnectionClosed, InvalidStatus, WebSocketException

        name, retry = f"WS /maps/{self.map_id}/stream", self.client.retry
        text = json.dumps(message)
        for attempt in range(retry.attempts):
            try:
                self.connect()
                self._ws.send(text)
                reply = json.loads(self._ws.recv(timeout=self.client.timeout))
                break
            except ConnectionClosed as err:
                self._ws = None
                code = err.rcvd.code if err.rcvd is not None else None
                if code is not None and 4400 <= code < 4500:  # the service closed it on purpose (4404: no map)
                    raise ServiceError(name, code - 4000, err.rcvd.reason) from None
                failure = err
            except (OSError, TimeoutError, InvalidStatus, WebSocketException) as err:
                self._ws, failure = None, err
            if attempt == retry.attempts - 1:
                raise ConnectionFailed(name, None, f"cannot stream from {self.url} ({failure})") from None
            self.client._sleep(retry.delay(attempt))
        if "error" in reply:
            raise StreamError(name, reply["error"], reply.get("detail"), reply)
        return Velocities.from_json(reply)
