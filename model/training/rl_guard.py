"""Training against the rule a run replaces (``train-rl --guard MODEL --guard-weight λ``, DESIGN §9/§12).

Selection alone (:mod:`model.training.selection`) can only pick among the θ a run visits; if every
one of them is behind the guard in some family, nothing passes. This module makes the step itself
mind the guard: every iteration the guard rule is rolled out beside the candidates, on each of the
job's scenarios with that scenario's seed (common random numbers, one more environment in the
batch of ``B``), and a scenario where the candidates' mean ``R_α`` is below the guard's counts
``1 + λ`` times in the fitness instead of once. The candidates' mean estimates the
Gaussian-smoothed reward ``E[R(θ + σε)]`` that ES climbs, not θ's own: perturbed rules are a
little worse on average, so a scenario where θ is level with the guard tends to count as behind. So the step leans toward the maps
where the run is doing harm, whichever family they are in, and never uses anything but rollouts
of RL rules on training scenarios: no expert, no validation or test map.

The guard must have the training net's architecture, or be its static form (a timed net trained
from a static rule): a static guard gains zero phase weights (:func:`~model.grnn.with_period`),
which answers exactly as the static rule does.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch

from model.grnn import GRNN, parameter_vector, with_period
from model.training.es import ask
from model.training.rl_jobs import WORST
from model.training.scenarios import Worlds, with_horizon
from model.weights import load
from sim.maps import Scenario
from sim.metrics import validation_scores


def guard_vector(net: GRNN, directory: str) -> torch.Tensor:
    """The guard's weights as a parameter vector of ``net``'s architecture, ``[n]``.

    Raises:
        ValueError: the guard's architecture is neither ``net``'s nor its static form.
    """
    guard, _ = load(directory)
    if net.config.timed and not guard.config.timed:
        guard = with_period(guard, net.config.period)
    if guard.config != net.config:
        raise ValueError(f"the guard {directory} has another architecture than the trained net "
                         f"({guard.config.to_dict()} vs {net.config.to_dict()})")
    return parameter_vector(guard).to(parameter_vector(net).dtype)


def weights(rewards: torch.Tensor, guard: torch.Tensor, weight: float) -> torch.Tensor:
    """Per-scenario weights of the fitness: ``1 + weight`` where the candidates are behind the guard.

    Args:
        rewards: ``[S, B]`` candidates' ``R_α`` (:data:`WORST` where not finite).
        guard: ``[S]`` the guard's ``R_α`` on the same scenarios and seeds.

    Returns:
        ``[S]`` float64. A scenario where the guard has no finite reward weighs 1; one where it has
        and no candidate has weighs ``1 + weight`` (the combiner skips it anyway).
    """
    out = torch.ones(rewards.shape[0], dtype=torch.float64)
    for j in range(rewards.shape[0]):
        if guard[j] <= WORST / 2:
            continue
        finite = rewards[j][rewards[j] > WORST / 2]
        if len(finite) == 0 or float(finite.mean()) < float(guard[j]):
            out[j] = 1.0 + weight
    return out


class GuardedEvaluator:
    """The in-process backend with the guard rolled out as one more environment per scenario.

    ``stats["guard_rewards"]`` holds the guard's ``R_α`` per job scenario; the R_0 / R_∞ means in
    ``stats`` are over the candidates' episodes only.
    """

    def __init__(self, net: GRNN, scenarios: Sequence[Scenario], config, fitness: Callable):
        """``fitness``: :func:`model.training.rl.population_fitness`, passed in so that this module
        does not import the loop that imports it."""
        self.net, self.config, self._fitness = net, config, fitness
        self.scenarios = [with_horizon(s, config.horizon) for s in scenarios]
        self.worlds = Worlds(self.scenarios)
        self.guard = guard_vector(net, config.guard)

    def __call__(self, state, job) -> tuple[torch.Tensor, dict]:
        _, candidates = ask(state, self.config.es)
        batch = torch.cat([candidates, self.guard[None].to(candidates.dtype)])
        rows, guard, metrics = [], [], []
        for index, seed in zip(job.scenarios, job.seeds):
            fitness, m = self._fitness(self.net, self.worlds[index], self.scenarios[index], batch, seed, job.alpha)
            rows.append(fitness[:-1])
            guard.append(float(fitness[-1]))
            metrics += m[:-1]
        return torch.stack(rows), {**validation_scores(metrics), "guard_rewards": guard}

    def tell(self, state, fitness: torch.Tensor) -> None:
        pass
