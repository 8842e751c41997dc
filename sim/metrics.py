"""Episode metrics (DESIGN §8): fraction of travel, the soft-min reward R_α, and what they hide.

``F_i = 1 − SD(x_i^T, g_i) / SD(x_i^0, g_i)`` per agent (1 for an agent that arrived), over the
eligible set ``A(S)``: agents born at ``t0 ≤ T − 2·SD(x^0, g)/v_max``, i.e. with time for twice
their free-flow trip (DESIGN §8's answer to "agents born too late to arrive").
``R_α = Σ F e^{−αF} / Σ e^{−αF}``: ``R_0`` is the mean, ``R_∞`` the minimum.

An episode's R enters means only when it is *scored* (:attr:`EpisodeMetrics.status`); the
others are counted, never dropped without a word (DESIGN §9 "Evaluation hides nothing").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

import torch


def fraction_of_travel(sd_end: torch.Tensor, sd_start: torch.Tensor, arrived: torch.Tensor) -> torch.Tensor:
    """``F = 1 − SD(x^T)/SD(x^0)``, exactly 1 for arrived agents.

    An agent that moved away from its goal gets a negative F, as DESIGN §8 allows.

    Shapes:
        sd_end, sd_start, arrived: [A] -> [A]
    """
    f = 1.0 - sd_end / sd_start.clamp_min(1e-12)
    return torch.where(arrived, torch.ones_like(f), f)


def eligible(birth: torch.Tensor, sd_start: torch.Tensor, horizon: int, v_max: float) -> torch.Tensor:
    """The agent set ``A(S)``: born early enough for twice the free-flow time.

    Shapes:
        birth, sd_start: [A] -> [A] bool
    """
    return birth <= horizon - 2.0 * sd_start / v_max


def soft_min(f: torch.Tensor, alpha: float, mask: torch.Tensor | None = None, dim: int = -1) -> torch.Tensor:
    """``R_α = Σ F e^{−αF} / Σ e^{−αF}`` over ``mask``; ``alpha = inf`` gives the minimum.

    Computed with a shift by the minimum so large α neither overflows nor underflows. An empty
    set gives NaN (there is nothing to measure), never a silent 0 or 1.

    Shapes:
        f: [..., A], mask: [..., A] bool -> [...]
    """
    mask = torch.ones_like(f, dtype=torch.bool) if mask is None else mask
    if f.shape[dim] == 0:
        return torch.full(f.sum(dim).shape, math.nan, dtype=f.dtype)
    big = torch.finfo(f.dtype).max
    low = torch.where(mask, f, big).amin(dim, keepdim=True)
    if math.isinf(alpha):
        out = low.squeeze(dim)
    else:
        w = torch.where(mask, torch.exp(-alpha * (f - low)), torch.zeros_like(f))
        out = (w * torch.where(mask, f, torch.zeros_like(f))).sum(dim) / w.sum(dim)
    return torch.where(mask.any(dim), out, torch.full_like(out, math.nan))


SCORED, UNSCORED, NONFINITE = "scored", "unscored", "nonfinite"


@dataclass(frozen=True)
class EpisodeMetrics:
    """Metrics of one episode in one environment (plain floats/ints, JSON-ready).

    ``born`` counts the agents spawned in the episode, ``delivered`` those that reached their
    goal, ``stuck`` those still alive at the horizon that made no progress in the last
    ``EpisodeConfig.stuck_window`` steps (see :attr:`stuck_share`), ``steps`` is the horizon.
    """

    R0: float
    Rinf: float
    eligible: int
    born: int
    delivered: int
    stuck: int
    time_ratio: float  # mean over arrived agents of (time to goal) / (free-flow time)
    collisions: int
    min_separation: float
    steps: int

    def as_dict(self) -> dict:
        """The fields only (the properties below follow from them)."""
        return dict(self.__dict__)

    @property
    def status(self) -> str:
        """How R enters means: :data:`SCORED`, :data:`UNSCORED` or :data:`NONFINITE`.

        ``unscored``: no agent was eligible, so R_0 and R_∞ are NaN (nothing to measure; a
        horizon too short for every group). ``nonfinite``: an eligible agent ended where ``SD``
        is infinite (a spot the inflated free space cannot reach), so ``F = −inf``, R_∞ = −inf
        and R_0 is NaN (the soft-min's weights are ``0·inf``). ``scored``: both R are finite.
        """
        if self.eligible == 0:
            return UNSCORED
        return SCORED if math.isfinite(self.R0) and math.isfinite(self.Rinf) else NONFINITE

    @property
    def delivered_per_1k(self) -> float:
        """Agents delivered per 1,000 steps: ``delivered / steps · 1000`` (a throughput that,
        unlike R_∞, one stuck agent among 240 does not set)."""
        return self.delivered / self.steps * 1000.0

    @property
    def stuck_share(self) -> float:
        """The share of born agents stuck at the horizon: ``stuck / born`` (0 when none was born).

        An agent counts as stuck when it is alive at the horizon ``T`` (not delivered) and
        ``T − t_p ≥ stuck_window`` (100), where ``t_p`` is its birth step or the last check (every
        ``check_every`` = 10 steps) at which its ``SD`` to the goal had fallen more than
        ``progress`` (0.1 block) below its value at the previous such step; so an agent born
        fewer than 100 steps before the horizon is never stuck.
        """
        return self.stuck / self.born if self.born else 0.0


def _finite_mean_std(values: Sequence[float]) -> tuple[float, float]:
    a = np.asarray([v for v in values if np.isfinite(v)], dtype=np.float64)
    return (float(a.mean()), float(a.std())) if len(a) else (math.nan, math.nan)


def validation_scores(metrics: Sequence[EpisodeMetrics]) -> dict:
    """Means (and stds) over episodes, as the training loops' validation reports them.

    R is NaN when no agent was eligible, and −inf when an agent ends where ``SD`` is infinite
    (seen on rl_train maps, for the expert too); one such episode would make the mean −inf, so
    R means and stds are over the finite (scored) episodes. ``nonfinite`` counts the others, as
    histories have since before the split (``nonfinite == unscored + minus_inf``): ``unscored``
    the episodes without an eligible agent, ``minus_inf`` those with R_∞ = −inf.
    """
    (r0, r0_std), (rinf, rinf_std) = _finite_mean_std([m.R0 for m in metrics]), _finite_mean_std([m.Rinf for m in metrics])
    status = [m.status for m in metrics]
    return {"R0": r0, "Rinf": rinf, "R0_std": r0_std, "Rinf_std": rinf_std,
            "nonfinite": sum(not np.isfinite(m.Rinf) for m in metrics),
            "unscored": status.count(UNSCORED), "minus_inf": status.count(NONFINITE),
            "delivered": float(np.mean([m.delivered for m in metrics])),
            "stuck": float(np.mean([m.stuck for m in metrics])), "collisions": int(sum(m.collisions for m in metrics))}
