"""The rule read as a field of soft traffic rules, one per free block (DESIGN §13).

Per block, the rule's answers ``v_k`` to the four unit headings ``d_k`` (E, N, W, S) at the block
centre (:func:`model.heading_responses`, in units of ``v_max``) are fitted by the one affine map
that reproduces them exactly, ``v(d) = A d + b``:

    b = ¼ Σ_k v_k            (bias: where every heading is pushed),
    A = ½ Σ_k v_k d_kᵀ       (how each axis is passed; the identity for no rule).

From ``b``, the symmetric part of ``A`` and the speeds ``|v_k|`` each block gets one class, tested
in this order (thresholds in :class:`Thresholds`, named and documented there):

- **directed** — a preferred direction: ``|b| ≥ directed_bias``. The direction is ``b``'s angle,
  rounded to ``direction_step``. Its limitation is RESTRICTED where no heading is answered against
  that direction (``v_k · û ≥ −restricted_slack`` for all k: VDA 5050's "never opposite"), else SOFT.
- **two-way** — a lane kept in both directions: eigenvalues ``λ1 ≥ λ2`` of ``(A + Aᵀ)/2`` differ by
  at least ``two_way_anisotropy``; the lane axis is ``λ1``'s eigenvector (mod π, rounded).
  RESTRICTED where cross traffic is all but stopped (``λ2 ≤ two_way_cross``), else SOFT.
- **slow** — a slow-down: mean speed ``¼ Σ|v_k| ≤ slow_ratio``; the limit is that ratio
  rounded down to ``speed_step`` (never above what the rule lets through).
- **free** — nothing to export; the rule passes headings through.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

import numpy as np

from model.policy import HEADINGS, LearnedPolicy, heading_responses
from sim.world import World

FREE, DIRECTED, TWO_WAY, SLOW = 0, 1, 2, 3
KIND_NAMES = ("free", "directed", "two_way", "slow")
_UNITS = HEADINGS.numpy()  # [4, 2] E, N, W, S


@dataclass(frozen=True, kw_only=True)
class Thresholds:
    """Where a block's response counts as a rule (fractions of ``v_max``).

    Attributes:
        directed_bias: ``|b|`` from which a block has a preferred direction. The RL rule of
            ``models/rl`` biases most blocks by 0.15–0.25 and lets every heading through (a soft
            rule); the IL rule turns every heading into one (``|b|`` ≈ 1).
        restricted_slack: how far against the direction an answer may point and still count as
            "never opposite" (RESTRICTED).
        two_way_anisotropy: ``λ1 − λ2`` from which a block is a two-way lane along ``λ1``'s axis.
        two_way_cross: ``λ2`` at or below which a two-way lane is RESTRICTED (no cross traffic).
        slow_ratio: mean speed at or below which a block is a slow-down.
        edge_pass: the least ``v(d) · d`` for which a move along heading ``d`` is an edge of the
            exported graphs; below it the rule forbids that move (a one-way lane).
        direction_step: directions are rounded to multiples of this (radians), so neighbouring
            blocks of one rule merge into one zone.
        speed_step: speed limits are rounded down to multiples of this.
    """

    directed_bias: float = 0.15
    restricted_slack: float = 0.05
    two_way_anisotropy: float = 0.3
    two_way_cross: float = 0.2
    slow_ratio: float = 0.8
    edge_pass: float = 0.25
    direction_step: float = math.pi / 4
    speed_step: float = 0.1

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


@dataclass(frozen=True)
class RuleField:
    """A rule's classes per free block of one world.

    Attributes:
        world: the map the rule was read on.
        responses: [B, 4, 2] the rule's answer to headings E, N, W, S, in units of ``v_max``.
        bias: [B, 2] ``b``; axis_gain: [B, 2] ``λ1, λ2``; axis: [B] ``λ1``'s axis angle in [0, π).
        speed: [B] mean speed ratio.
        kind: [B] FREE, DIRECTED, TWO_WAY or SLOW.
        direction: [B] the exported direction (rad, rounded): DIRECTED's preferred direction,
            TWO_WAY's axis in [0, π); 0 elsewhere.
        restricted: [B] bool, RESTRICTED (else SOFT) for DIRECTED and TWO_WAY blocks.
        limit: [B] speed limit ratio for SLOW blocks (rounded down); 1 elsewhere.
        passes: [B, 4] ``v(d_k) · d_k``: how much of a move along heading k the rule lets through.
        thresholds: what the classes were cut at.
        rule: which rule this is (a model label or ``baseline``).
        step: for a timed rule, the step its field was read at (a snapshot of one phase).
        period: a timed rule's cycle in steps; None (and ``step`` None) for a static rule.
    """

    world: World
    responses: np.ndarray
    bias: np.ndarray
    axis_gain: np.ndarray
    axis: np.ndarray
    speed: np.ndarray
    kind: np.ndarray
    direction: np.ndarray
    restricted: np.ndarray
    limit: np.ndarray
    passes: np.ndarray
    thresholds: Thresholds
    rule: str
    step: float | None = None
    period: int | None = None

    def counts(self) -> dict[str, int]:
        """Blocks per class, by name."""
        return {name: int((self.kind == k).sum()) for k, name in enumerate(KIND_NAMES)}


def _round_angle(angle: np.ndarray, step: float, period: float) -> np.ndarray:
    return np.mod(np.round(angle / step) * step, period)


def classify(world: World, responses: np.ndarray, thresholds: Thresholds = Thresholds(),
             rule: str = "learned") -> RuleField:
    """Classes of every block from the rule's heading responses.

    Args:
        responses: the rule's velocities for ``v̄ = v_max · d_k`` (not yet divided by ``v_max``).

    Shapes:
        responses [B, 4, 2] -> a RuleField of B blocks
    """
    t = thresholds
    v = np.asarray(responses, dtype=np.float64) / world.v_max  # [B, 4, 2]
    bias = v.mean(1)  # [B, 2]
    gain = 0.5 * np.einsum("bki,kj->bij", v, _UNITS)  # A, [B, 2, 2]
    sym = 0.5 * (gain + gain.transpose(0, 2, 1))
    eigenvalues, eigenvectors = np.linalg.eigh(sym)  # ascending
    axis_gain = eigenvalues[:, ::-1].copy()  # λ1 ≥ λ2
    major = eigenvectors[:, :, 1]
    axis = np.mod(np.arctan2(major[:, 1], major[:, 0]), math.pi)
    speed = np.linalg.norm(v, axis=-1).mean(1)
    passes = np.einsum("bki,ki->bk", v, _UNITS)

    count = len(v)
    kind = np.full(count, FREE, dtype=np.int64)
    direction = np.zeros(count)
    restricted = np.zeros(count, dtype=bool)
    limit = np.ones(count)

    strength = np.linalg.norm(bias, axis=-1)
    directed = strength >= t.directed_bias
    heading = np.arctan2(bias[:, 1], bias[:, 0])
    unit = bias / np.maximum(strength, 1e-12)[:, None]
    kind[directed] = DIRECTED
    direction[directed] = _round_angle(heading[directed], t.direction_step, 2 * math.pi)
    never_against = (np.einsum("bki,bi->bk", v, unit) >= -t.restricted_slack).all(1)
    restricted[directed] = never_against[directed]

    two_way = ~directed & (axis_gain[:, 0] - axis_gain[:, 1] >= t.two_way_anisotropy)
    kind[two_way] = TWO_WAY
    direction[two_way] = _round_angle(axis[two_way], t.direction_step, math.pi)
    restricted[two_way] = axis_gain[two_way, 1] <= t.two_way_cross

    slow = (kind == FREE) & (speed <= t.slow_ratio)
    kind[slow] = SLOW
    limit[slow] = np.maximum(np.floor(speed[slow] / t.speed_step + 1e-9) * t.speed_step, t.speed_step)
    return RuleField(world=world, responses=v, bias=bias, axis_gain=axis_gain, axis=axis, speed=speed, kind=kind,
                     direction=direction, restricted=restricted, limit=limit, passes=passes, thresholds=t, rule=rule)


def read_rule(world: World, policy: LearnedPolicy | None, thresholds: Thresholds = Thresholds(),
              rule: str | None = None, step: float | None = None) -> RuleField:
    """:func:`classify` the rule's :func:`~model.heading_responses` on ``world`` (None: the baseline).

    A timed rule has no one field: it is read at ``step`` (required), and the field records the
    step and the period; a static rule ignores ``step``.

    Raises:
        ValueError: a timed rule without ``step``.
    """
    timed = policy is not None and policy.timed
    _centres, v = heading_responses(world, policy, step=step if timed else None)
    field = classify(world, v.numpy(), thresholds, rule or ("baseline" if policy is None else "learned"))
    if not timed:
        return field
    return dataclasses.replace(field, step=float(step), period=policy.net.config.period)
