"""What one ES iteration simulates, and how its scenarios combine into one fitness (DESIGN §9,
"RL for every map").

An iteration draws ``scenarios_per_iteration`` training scenarios, stratified over families and
over the size buckets the curriculum allows at ``t``, each with its own rollout seed; every
candidate is rolled out on each of them with that scenario's seed (common random numbers). The
draw is a pure function of ``(seed, t)`` and the scenario list, so a resumed run and every Ray
replica see the same jobs without any RNG state being saved or sent.

Curriculum: stages ``(start, max_side, max_agents)``. A scenario's bucket is the first stage
whose limits it fits (``max(width, height) ≤ max_side`` and ``max_agents ≤ max_agents``; None =
no limit); from iteration ``start`` on, the buckets of that stage and of all earlier ones are
allowed. The iteration's slots cycle over the allowed buckets (offset by t), so once the last
stage is open every iteration sees small, medium and large maps, and large maps take at most
their share of slots (they cost far more per episode).

Fitness: per scenario the candidates' ``R_α`` are turned into centred ranks in [−0.5, 0.5]
(ties share their mean), then averaged over the scored scenarios. Ranks, not raw ``R_α``: a
large, dense map has a different spread of ``R_α`` across candidates than a small one, and a
raw mean would let whichever spreads most decide the step; ranks give every scenario one equal
vote. A scenario where no candidate has a finite reward is skipped and reported.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from model.training.es import centered_ranks
from sim.maps import Scenario

# A candidate whose episode has no finite reward (no eligible agent, or an agent left where SD
# is infinite) ranks below every finite one; ranks are all the utilities see.
WORST = -1e9


@dataclass(frozen=True)
class Stage:
    """From iteration ``start`` on, scenarios up to ``max_side`` blocks a side and ``max_agents``
    agents are allowed (None: no limit)."""

    start: int
    max_side: int | None = None
    max_agents: int | None = None

    def fits(self, scenario: Scenario) -> bool:
        side = max(scenario.width, scenario.height)
        return ((self.max_side is None or side <= self.max_side)
                and (self.max_agents is None or scenario.max_agents <= self.max_agents))


def default_curriculum(iterations: int) -> tuple[Stage, ...]:
    """Small maps (≤ 24 a side, ≤ 80 agents) first, medium (≤ 40, ≤ 160) from 1/5 of the run,
    all sizes (up to 64, 240 agents) from 2/5, so the last 3/5 (where α nears its cap) see all."""
    return (Stage(0, 24, 80), Stage(iterations // 5, 40, 160), Stage(2 * iterations // 5))


def all_sizes_curriculum() -> tuple[Stage, ...]:
    """The buckets of :func:`default_curriculum`, all open from iteration 0: every iteration's
    slots cycle over small, medium and large maps (for a run that starts from a trained rule)."""
    return (Stage(0, 24, 80), Stage(0, 40, 160), Stage(0))


def check_curriculum(stages: Sequence[Stage]) -> None:
    if not stages or stages[0].start != 0 or any(b.start < a.start for a, b in zip(stages, stages[1:])):
        raise ValueError(f"curriculum stages must start at 0 and be ordered by start, got {stages}")


def buckets(scenarios: Sequence[Scenario], stages: Sequence[Stage]) -> list[int | None]:
    """The bucket (stage index) of each scenario; None where it fits no stage (never drawn)."""
    return [next((i for i, s in enumerate(stages) if s.fits(sc)), None) for sc in scenarios]


def stage_at(stages: Sequence[Stage], iteration: int) -> int:
    """Index of the last stage started by ``iteration``."""
    return max(i for i, s in enumerate(stages) if s.start <= iteration)


@dataclass(frozen=True)
class Job:
    """What one iteration simulates: training scenarios ``scenarios`` (indices), rollout seed
    ``seeds[j]`` for every environment of scenario j, rewards at ``alpha``."""

    iteration: int
    scenarios: tuple[int, ...]
    seeds: tuple[int, ...]
    alpha: float


def job_for(seed: int, iteration: int, families: Sequence[str], bucket: Sequence[int | None],
            stages: Sequence[Stage], count: int, alpha: float) -> Job:
    """The iteration's scenarios and seeds, a pure function of its arguments (no RNG state).

    Slot j takes bucket ``allowed[(t + j) mod len(allowed)]`` and a family not yet used this
    iteration (at random among those with a scenario in that bucket; families repeat only when
    all are used), then a scenario of that (family, bucket) at random. Without any allowed
    scenario the allowed set widens to every bucketed one.

    Args:
        families: family of each training scenario ("" where unknown).
        bucket: :func:`buckets` of the training scenarios.
    """
    rng = np.random.default_rng([seed, iteration, 0x5EED])
    allowed = list(range(stage_at(stages, iteration) + 1))
    if not any(b in allowed for b in bucket):
        allowed = sorted({b for b in bucket if b is not None})
    if not allowed:
        raise ValueError("no training scenario fits the curriculum")
    pools: dict[tuple[int, str], list[int]] = {}
    for i, (b, f) in enumerate(zip(bucket, families)):
        if b in allowed:
            pools.setdefault((b, f), []).append(i)
    present = [b for b in allowed if any(k[0] == b for k in pools)]
    used: set[str] = set()
    picks, seeds = [], []
    for j in range(count):
        b = present[(iteration + j) % len(present)]
        names = sorted(f for bb, f in pools if bb == b)
        fresh = [f for f in names if f not in used] or names
        family = fresh[int(rng.integers(len(fresh)))]
        used.add(family)
        if used >= set(families):
            used.clear()
        pool = pools[(b, family)]
        picks.append(pool[int(rng.integers(len(pool)))])
        seeds.append(int(rng.integers(2**31 - 1)))
    return Job(iteration, tuple(picks), tuple(seeds), alpha)


def combine(rewards: torch.Tensor, weights: torch.Tensor | None = None) -> tuple[torch.Tensor, list[int]]:
    """One fitness per candidate from per-scenario rewards.

    Args:
        rewards: ``[S, B]`` float64, ``R_α`` of candidate k on the iteration's scenario j
            (:data:`WORST` where not finite).
        weights: ``[S]`` positive weights of the scenarios (the guard's,
            :func:`model.training.rl_guard.weights`); None: all equal.

    Returns:
        ``(fitness [B] float64, skipped)``: the (weighted) mean over scored scenarios of the
        centred ranks (all zeros, hence no step, when every scenario is skipped) and the slots j
        skipped because no candidate had a finite reward there.
    """
    if rewards.dim() != 2:
        raise ValueError(f"rewards must be [S, B], got {tuple(rewards.shape)}")
    scored = [j for j in range(rewards.shape[0]) if bool((rewards[j] > WORST / 2).any())]
    skipped = [j for j in range(rewards.shape[0]) if j not in scored]
    if not scored:
        return torch.zeros(rewards.shape[1], dtype=torch.float64), skipped
    ranks = torch.stack([centered_ranks(rewards[j]) for j in scored])
    if weights is None:
        return ranks.mean(0), skipped
    w = weights[scored].to(ranks.dtype)
    return (w[:, None] * ranks).sum(0) / w.sum(), skipped
