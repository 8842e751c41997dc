"""Ray backend for :mod:`model.training.rl`: the population of one ES iteration spread over actors.

Salimans et al. 2017's scheme: every actor holds a replica of the ES state (θ, t, α, seed) and
regenerates the perturbations from ``(seed, t)`` itself, so per iteration only the job (scenario
indices, their rollout seeds, α) goes out and ``S × B`` rewards come back; the driver combines
them into ``B`` fitness values (:func:`~model.training.rl_jobs.combine`) and each actor applies
the same ``tell`` to its replica. θ travels once, when the actors start or the driver resumes.

Optional: ``pip install 'traffic-rules[ray]'``. The in-process batched simulator stays the
default because on one 2-core machine it is faster (no process start, one batch of B).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from model.grnn import GRNN, GRNNConfig
from model.training.es import ESState, ask, from_state_dict, state_dict, tell
from model.training.rl import RLConfig, job_rewards
from model.training.rl_jobs import Job
from model.training.scenarios import Worlds, with_horizon
from sim.maps import Scenario, parse_scenario
from sim.metrics import validation_scores


class _Worker:
    """One Ray actor: a replica of the ES state and the worlds of the training scenarios."""

    def __init__(self, architecture: dict, scenarios: list[dict], config: dict):
        torch.set_num_threads(1)  # one actor per core; the net's ops are too small to split
        self.net = GRNN(GRNNConfig(**architecture))
        self.config = RLConfig.from_dict(config)
        self.scenarios = [with_horizon(parse_scenario(s), self.config.horizon) for s in scenarios]
        self.worlds = Worlds(self.scenarios)
        self.state: ESState | None = None

    def load(self, es: dict) -> int:
        self.state = from_state_dict(es)
        return self.state.iteration

    def evaluate(self, job: Job, indices: list[int]) -> tuple[torch.Tensor, list]:
        """Rewards ``[S, len(indices)]`` of this actor's candidates on the job's scenarios, and their metrics."""
        if self.state is None or self.state.iteration != job.iteration:
            raise RuntimeError(f"replica at iteration {None if self.state is None else self.state.iteration}, "
                               f"job for {job.iteration}")
        _, candidates = ask(self.state, self.config.es)
        return job_rewards(self.net, self.worlds, self.scenarios, candidates[indices], job)

    def tell(self, fitness: torch.Tensor) -> int:
        eps, _ = ask(self.state, self.config.es)
        self.state = tell(self.state, self.config.es, eps, fitness)
        return self.state.iteration


class RayEvaluator:
    """``Evaluator`` over ``workers`` Ray actors (a local cluster unless ``address`` is given).

    Args:
        net: gives the architecture (weights travel as the ES state's θ).
        scenarios: the training set, sent to every actor once.
        address: an existing Ray cluster (``"auto"`` or ``"ray://host:port"``); None starts a
            local one with ``workers`` CPUs.
    """

    def __init__(self, net: GRNN, scenarios: Sequence[Scenario], config: RLConfig, workers: int = 2,
                 address: str | None = None):
        import ray

        if config.es.population < workers:
            raise ValueError(f"{workers} workers for a population of {config.es.population}")
        self._ray = ray
        self._own = not ray.is_initialized()
        if self._own:
            ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False,
                     log_to_driver=False, configure_logging=False)
        actor = ray.remote(num_cpus=1)(_Worker)
        specs = [s.model_dump(mode="json") for s in scenarios]
        self.actors = [actor.remote(net.config.to_dict(), specs, config.to_dict()) for _ in range(workers)]
        self.config = config
        self.shares = [a.tolist() for a in np.array_split(np.arange(config.es.population), workers)]
        self._synced: int | None = None

    def __call__(self, state: ESState, job: Job) -> tuple[torch.Tensor, dict]:
        ray = self._ray
        if self._synced != state.iteration:  # first call, or the driver resumed from a checkpoint
            ray.get([a.load.remote(state_dict(state)) for a in self.actors])
            self._synced = state.iteration
        parts = ray.get([a.evaluate.remote(job, share) for a, share in zip(self.actors, self.shares)])
        rewards = torch.cat([f for f, _ in parts], dim=1)
        metrics = [m for _, ms in parts for m in ms]
        return rewards, validation_scores(metrics)

    def tell(self, state: ESState, fitness: torch.Tensor) -> None:
        iterations = self._ray.get([a.tell.remote(fitness) for a in self.actors])
        if any(i != state.iteration + 1 for i in iterations):
            raise RuntimeError(f"replicas at iterations {iterations}, driver at {state.iteration + 1}")
        self._synced = state.iteration + 1

    def close(self) -> None:
        for a in self.actors:
            self._ray.kill(a)
        if self._own:
            self._ray.shutdown()
