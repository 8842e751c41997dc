"""One export, as files: ``export(field, format, options) -> {name: bytes}``.

The CLI writes them into a folder and the service zips the same bytes, so the two agree byte for
byte given the same options (the VDA 5050 message carries its ``timestamp``: pass one to compare).
Every format also writes ``summary.json``: the rule, the thresholds, blocks per class and how many
graph moves had to be put back against the rule (:mod:`model.export.graph`); for a timed rule,
whose field changes over its cycle, also the ``time`` (step) it is a snapshot of and its ``period``.
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path

from model.export import nav2, rmf, vda5050
from model.export.field import RuleField, Thresholds, read_rule
from model.export.graph import block_graph
from model.policies import PolicyError
from model.policy import LearnedPolicy
from model.weights import WeightsError, load
from sim.maps import Scenario
from sim.world import World

FORMATS = ("vda5050", "nav2", "rmf")


@dataclass(frozen=True, kw_only=True)
class ExportOptions:
    """What the standards need and a rule does not know.

    Attributes:
        block_size: metres per block (coordinates, costs, the mask's resolution).
        max_speed: the robots' full speed in m/s; VDA 5050 and RMF speed limits are absolute.
        map_id: the fleet's id of this map (VDA 5050 ``mapId``); default the map's name.
        timestamp: the VDA 5050 message time (ISO 8601, UTC); default now.
        manufacturer, serial_number: the VDA 5050 header's, for a message to a whole fleet.
    """

    block_size: float = 1.0
    max_speed: float = 1.0
    map_id: str | None = None
    timestamp: str | None = None
    manufacturer: str = "traffic-rules"
    serial_number: str = "fleet"

    def __post_init__(self):
        for name in ("block_size", "max_speed"):
            value = getattr(self, name)
            if not (value > 0 and value < float("inf")):
                raise ValueError(f"{name} must be a positive number, got {value!r}")


def utc_stamp() -> str:
    """Now, as a VDA 5050 ``timestamp`` (ISO 8601, UTC, milliseconds)."""
    t = datetime.now(timezone.utc)
    return t.strftime("%Y-%m-%dT%H:%M:%S.") + f"{t.microsecond // 1000:03d}Z"


def export(field: RuleField, fmt: str, options: ExportOptions = ExportOptions()) -> dict[str, bytes]:
    """The files of format ``fmt`` (one of :data:`FORMATS`) for the rule ``field``.

    Raises:
        ValueError: an unknown format, naming the known ones.
    """
    if fmt not in FORMATS:
        raise ValueError(f"unknown export format {fmt!r}: use one of {', '.join(FORMATS)}")
    graph = block_graph(field)
    o = options
    if fmt == "vda5050":
        message = vda5050.zone_set(field, block_size=o.block_size, max_speed=o.max_speed,
                                   map_id=o.map_id or field.world.spec.name, timestamp=o.timestamp or utc_stamp(),
                                   manufacturer=o.manufacturer, serial_number=o.serial_number)
        out = {"zone_set.json": (json.dumps(message, indent=1) + "\n").encode()}
    elif fmt == "nav2":
        out = nav2.files(field, graph, block_size=o.block_size)
    else:
        out = rmf.files(field, graph, block_size=o.block_size, max_speed=o.max_speed)
    summary = {"format": fmt, "map": field.world.spec.name, "rule": field.rule, "blocks": field.counts(),
               "moves": int(len(graph.src)), "moves_against_rule": int(graph.repaired.sum()),
               "thresholds": asdict(field.thresholds), "block_size": o.block_size, "max_speed": o.max_speed}
    if field.period is not None:  # static summaries stay byte for byte as before timed rules
        summary |= {"time": field.step, "period": field.period}
    out["summary.json"] = (json.dumps(summary, indent=1) + "\n").encode()
    return out


def zipped(files: dict[str, bytes]) -> bytes:
    """The files as one zip, entries in name order with a fixed date, so equal files zip equally."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name in sorted(files):
            archive.writestr(zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)), files[name],
                             compress_type=zipfile.ZIP_DEFLATED)
    return buffer.getvalue()


class TimeNeeded(PolicyError):
    """A timed rule was to be exported without the step to snapshot its field at."""


def policy_on(spec, target: str) -> tuple[World, LearnedPolicy | None, str]:
    """The world, the policy (None: the baseline) and the label of rule ``target`` on a map or scenario.

    ``target`` is ``baseline`` or a model directory. A scenario brings its agents; a plain map takes
    the radius and speed the model was trained for (the baseline: 0.3 and 0.2, the service's defaults).

    Raises:
        PolicyError: ``target`` is no model directory, or its weights are refused.
    """
    def world_for(radius: float, v_max: float) -> World:
        return World.for_scenario(spec) if isinstance(spec, Scenario) else World.build(spec, radius, v_max)

    if target == "baseline":
        return world_for(0.3, 0.2), None, "baseline"
    if not Path(target).is_dir():
        raise PolicyError(f"unknown rule {target!r}: use baseline or a model directory (models/rl); "
                          "the expert routes by goal and has no field to export")
    try:
        net, meta = load(target)
    except WeightsError as err:
        raise PolicyError(str(err)) from None
    world = world_for(meta.radius, meta.v_max)
    return world, LearnedPolicy(world, net), Path(target).name


def rule_on(spec, target: str, thresholds: Thresholds = Thresholds(), step: float | None = None) -> RuleField:
    """The rule ``target`` (``baseline`` or a model directory) read on a map or scenario (:func:`policy_on`).

    A timed model is read at ``step`` (its field at that time); a static one ignores it.

    Raises:
        PolicyError: as :func:`policy_on`; :class:`TimeNeeded` for a timed model without ``step``.
    """
    world, policy, label = policy_on(spec, target)
    if policy is not None and policy.timed and step is None:
        raise TimeNeeded(f"{target} is a timed rule (period {policy.net.config.period} steps): its field changes "
                         "over the cycle, so give the time (a step) to export it at")
    return read_rule(world, policy, thresholds, rule=label, step=step)
