"""Episode metrics (DESIGN §8): fraction of travel, the soft-min reward R_α, and what they hide.

``F_i = 1 − SD(x_i^T, g_i) / SD(x_i^0, g_i)`` per agent (1 for an agent that arrived), over the
eligible set ``A(S)``: agents born at ``t0 ≤ T − 2·SD(x^0, g)/v_max``, i.e. with time for twice
their free-flow trip (DESIGN §8's answer to "agents born too late to arrive").
``R_α = Σ F e^{−αF} / Σ e^{−αF}``: ``R_0`` is the mean, ``R_∞`` the minimum.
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


@dataclass(frozen=True)
class EpisodeMetrics:
    """Metrics of one episode in one environment (plain floats/ints, JSON-ready)."""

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
        return dict(self.__dict__)


def _finite_mean_std(values: Sequence[float]) -> tuple[float, float]:
    a = np.asarray([v for v in values if np.isfinite(v)], dtype=np.float64)
    return (float(a.mean()), float(a.std())) if len(a) else (math.nan, math.nan)


def validation_scores(metrics: Sequence[EpisodeMetrics]) -> dict:
    """Means (and stds) over episodes, as the training loops' validation reports them.

    R is NaN when no agent was eligible, and −inf when an agent ends where ``SD`` is infinite
    (seen on rl_train maps, for the expert too); one such episode would make the mean −inf, so
    R means and stds are over the finite episodes and ``nonfinite`` counts the others.
    """
    (r0, r0_std), (rinf, rinf_std) = _finite_mean_std([m.R0 for m in metrics]), _finite_mean_std([m.Rinf for m in metrics])
    return {"R0": r0, "Rinf": rinf, "R0_std": r0_std, "Rinf_std": rinf_std,
            "nonfinite": sum(not np.isfinite(m.Rinf) for m in metrics),
            "delivered": float(np.mean([m.delivered for m in metrics])),
            "stuck": float(np.mean([m.stuck for m in metrics])), "collisions": int(sum(m.collisions for m in metrics))}
