"""Bounds on a model sidecar, checked before ``model.weights.load`` builds (allocates) the net.

The loader checks that a sidecar is well formed, not that it is small: ``hidden: 10**7`` would
allocate a net of 10^14 parameters before any tensor is compared, ``k: 10**9`` would make every
map upload run 10^9 recurrent iterations, and ``v_max: 1e300`` is no robot. Here each size that
drives time or memory is bounded by the settings, so such a file is a 422, never a 500 or a hang.
"""

from __future__ import annotations

import json

from model import SIDECAR_FILE
from model.grnn import MAX_PERIOD
from server.errors import Invalid
from server.settings import Settings


def _depth(value, limit: int) -> bool:
    """Whether ``value`` nests at most ``limit`` levels of objects and arrays (iterative: no recursion)."""
    stack = [(value, 1)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, (dict, list)):
            if level > limit:
                return False
            stack.extend((v, level + 1) for v in (item.values() if isinstance(item, dict) else item))
    return True


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_sidecar(blob: bytes, settings: Settings) -> None:
    """Refuse a sidecar whose sizes exceed the settings' bounds.

    What is malformed in other ways (not JSON, missing keys, wrong types) is left to the
    loader, whose messages name the problem.

    Raises:
        Invalid: located at ``model.json`` with the field, its value and the bound.
    """
    def refuse(msg: str):
        raise Invalid([(SIDECAR_FILE, msg)])

    try:
        side = json.loads(blob)
    except RecursionError:
        refuse(f"nested more than {settings.max_sidecar_depth} levels deep")
    except ValueError:  # not JSON (or not UTF-8): the loader says so
        return
    if not isinstance(side, dict):
        return
    if not _depth(side, settings.max_sidecar_depth):
        refuse(f"nested more than {settings.max_sidecar_depth} levels deep")
    arch, agent = side.get("architecture"), side.get("agent")
    if isinstance(arch, dict):
        for key, bound in (("k", settings.max_model_k), ("hidden", settings.max_model_hidden)):
            value = arch.get(key)
            if _number(value) and not 1 <= value <= bound:
                refuse(f"architecture.{key} = {value!r} is outside [1, {bound}]")
        # The phase input costs nothing per step; the bound is the loader's (model.grnn), said here
        # with the field's name and value like the others.
        period = arch.get("period")
        if _number(period) and not 2 <= period <= MAX_PERIOD:
            refuse(f"architecture.period = {period!r} is outside [2, {MAX_PERIOD}] steps (a timed rule's cycle)")
    if isinstance(agent, dict):
        # The bounds of a scenario's agent (sim.maps.AgentParams), in blocks and blocks per step.
        radius, v_max = agent.get("radius"), agent.get("v_max")
        if _number(radius) and not 0 < radius < 1:
            refuse(f"agent.radius = {radius!r} must be in (0, 1) blocks")
        if _number(v_max) and not 0 < v_max <= 1:
            refuse(f"agent.v_max = {v_max!r} must be in (0, 1] blocks per step")
