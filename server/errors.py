"""Errors the services raise; ``server.app`` answers each with its status and a located detail."""

from __future__ import annotations


def format_loc(parts) -> str:
    """``("body", "agents", 0, "goal")`` -> ``"agents[0].goal"``: the style of sim.maps' located errors."""
    parts = list(parts)
    if parts[:1] == ["body"]:
        parts = parts[1:]
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


class ServiceError(Exception):
    """A request the service refuses. ``detail`` is a message or ``[(loc, msg), ...]``."""

    status = 400

    def __init__(self, detail: str | list[tuple[str, str]]):
        self.detail = detail
        super().__init__(detail if isinstance(detail, str) else "; ".join(f"{l}: {m}" for l, m in detail))

    def body(self) -> dict:
        if isinstance(self.detail, str):
            return {"detail": self.detail}
        return {"detail": [{"loc": loc, "msg": msg} for loc, msg in self.detail]}


class NotFound(ServiceError):
    status = 404


class Invalid(ServiceError):
    status = 422


class TooLarge(ServiceError):
    status = 413


class Unsupported(ServiceError):
    status = 415


class Conflict(ServiceError):
    status = 409


class NotImplementedYet(ServiceError):
    status = 501


class TooMany(ServiceError):
    status = 429


class Busy(ServiceError):
    status = 503


class StorageFull(ServiceError):
    """A write the data volume refused (full, read-only): 507 Insufficient Storage."""

    status = 507
