"""A phase plan: a timed rule's whole cycle in one export, with the schedule to switch on.

A timed rule (DESIGN §12) has one field per moment of its cycle of P steps, and no fleet
standard here has zones that change with a signal phase. A plan cuts the cycle [t0, t0 + P) into
N equal windows; window k is [t0 + kP/N, t0 + (k+1)P/N) and its files, ``phase-KK/...``, are the
single :func:`~model.export.export` of the field read at the window's middle step. ``schedule.json``
says which folder holds at which step (and second), so a fleet manager switches zone sets, route
graphs or lanes on time: at step t, phase ``floor(((t − t0) mod P) / (P/N))``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers

from model.export.field import Thresholds, read_rule
from model.export.files import FORMATS, ExportOptions, export, utc_stamp
from model.policy import LearnedPolicy
from sim.world import World

MAX_PHASES = 120  # each phase is one reading of the field and one export: N is the work


class PlanError(ValueError):
    """A plan that cannot be made; ``field`` names the input at fault (``phases``, ``format``, ...)."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(message)


def phase_limit(period: int) -> int:
    """The most phases a plan of a rule with this period may have: min(P, 120)."""
    return min(int(period), MAX_PHASES)


def check_phases(period: int | None, phases) -> int:
    """``phases`` if a plan of a rule with ``period`` (None: static) may have that many, else :class:`PlanError`."""
    if isinstance(phases, bool) or not isinstance(phases, numbers.Integral):
        raise PlanError("phases", f"phases must be an integer, got {phases!r}")
    if period is None:
        raise PlanError("phases", "the rule is static: one field; export without phases")
    limit = phase_limit(period)
    if not 2 <= phases <= limit:
        raise PlanError("phases", f"phases must be from 2 to {limit} (min(period {period}, {MAX_PHASES})), "
                                  f"got {phases}")
    return int(phases)


def windows(start: float, period: int, phases: int) -> list[tuple[float, float, float]]:
    """The plan's windows ``(start, end, snapshot)`` in absolute steps, k = 0 .. N−1.

    Each bound is ``t0 + (k·P) / N`` from whole numbers, so window k ends exactly where k + 1
    starts and the last ends at ``t0 + P``. The snapshot is the window's middle: the field moves
    through the window while its files stand still, and the middle is the best single
    representative of the window, no step of it more than half a window away (the start would be
    a whole window away from the window's end, always late).
    """
    def at(twice_k: int) -> float:  # t0 + (twice_k / 2) · P / N
        return start + (twice_k * period) / (2 * phases)

    return [(at(2 * k), at(2 * k + 2), at(2 * k + 1)) for k in range(phases)]


def phase_at(step: float, start: float, period: int, phases: int) -> int:
    """Which phase of the plan holds at ``step``: ``floor(((t − t0) mod P) / (P/N))``."""
    return min(int(math.floor(((step - start) % period) * phases / period)), phases - 1)


def _number(x: float) -> str:
    """``x`` as written in the schedule's ``how``: whole steps without a fraction, else exactly."""
    return str(int(x)) if float(x).is_integer() else repr(float(x))


def phase_plan(world: World, policy: LearnedPolicy | None, fmt: str, options: ExportOptions = ExportOptions(), *,
               phases: int, start: float = 0.0, seconds_per_step: float = 0.2,
               thresholds: Thresholds = Thresholds(), rule: str | None = None) -> dict[str, bytes]:
    """The files of a phase plan of format ``fmt``: ``phase-KK/<the format's files>`` and ``schedule.json``.

    Args:
        world, policy: the map and its timed rule (a static rule or the baseline is refused).
        fmt: one of :data:`~model.export.FORMATS`.
        options: as for one export; a missing VDA 5050 ``timestamp`` is the time of writing,
            one for every phase, so each folder is byte for byte ``export`` at its snapshot step
            with these options and that timestamp.
        phases: N, an integer, 2 ≤ N ≤ min(P, 120).
        start: t0, the step the cycle is cut from (steps since the map's epoch).
        seconds_per_step: the fleet's clock, for the schedule's seconds (1/5: the service's default).
        thresholds, rule: as for :func:`~model.export.read_rule`.

    Returns:
        file name (``/``-separated) -> bytes. KK is zero-padded to at least two digits. Each
        window in ``schedule.json`` has ``index``, ``start``, ``end``, ``snapshot`` (absolute
        steps), ``start_s``, ``end_s`` (seconds from t0), ``folder``, for VDA 5050 its
        ``zoneSetId``, and ``same_as`` j where its files but summary.json equal phase j's.

    Raises:
        PlanError: naming the input: an unknown ``format``, ``phases`` that is not an integer or
            out of range, or a static rule (``phases``: it has one field), a bad ``start`` or
            ``seconds_per_step``. Nothing is read before the inputs are checked.
    """
    if fmt not in FORMATS:
        raise PlanError("format", f"unknown export format {fmt!r}: use one of {', '.join(FORMATS)}")
    period = policy.net.config.period if policy is not None and policy.timed else None
    phases = check_phases(period, phases)
    if not 0 <= start < math.inf:
        raise PlanError("start", f"start must be a step ≥ 0, got {start!r}")
    if not 0 < seconds_per_step < math.inf:
        raise PlanError("seconds_per_step", f"seconds_per_step must be a positive number, got {seconds_per_step!r}")
    start = float(start)
    if options.timestamp is None:
        options = dataclasses.replace(options, timestamp=utc_stamp())

    width = max(2, len(str(phases - 1)))
    out: dict[str, bytes] = {}
    seen: dict[tuple, int] = {}
    schedule = []
    for k, (begin, end, snapshot) in enumerate(windows(start, period, phases)):
        folder = f"phase-{k:0{width}d}"
        files = export(read_rule(world, policy, thresholds, rule=rule, step=snapshot), fmt, options)
        out |= {f"{folder}/{name}": data for name, data in files.items()}
        # Seconds from the offsets kP/N, not from begin − t0, which has rounded where t0 is large.
        entry = {"index": k, "start": begin, "end": end, "snapshot": snapshot,
                 "start_s": k * period / phases * seconds_per_step,
                 "end_s": (k + 1) * period / phases * seconds_per_step, "folder": folder}
        if fmt == "vda5050":
            entry["zoneSetId"] = json.loads(files["zone_set.json"])["zoneSet"]["zoneSetId"]
        # Every phase keeps its folder (no dedupe: phase k is always phase-KK); ``same_as`` j says
        # that what a fleet reads equals the first such phase j's. summary.json is left out of the
        # comparison: it records each phase's own snapshot step.
        fleet = tuple(sorted((name, data) for name, data in files.items() if name != "summary.json"))
        if fleet in seen:
            entry["same_as"] = seen[fleet]
        seen.setdefault(fleet, k)
        schedule.append(entry)
    head = {"format": fmt, "map": world.spec.name, "rule": rule or "learned", "period": period, "phases": phases,
            "start": start, "seconds_per_step": seconds_per_step, "period_s": period * seconds_per_step,
            "how": f"at step t, use phase floor(((t - {_number(start)}) mod {period}) / ({period}/{phases}))",
            "windows": schedule}
    out["schedule.json"] = (json.dumps(head, indent=1) + "\n").encode()
    return out
