"""Reinforcement learning of the rule by evolution strategies (paper §IV-C Alg. 1, DESIGN §9).

No expert anywhere: the only signal is the congestion reward ``R_α`` (DESIGN §8) of rollouts.
One iteration ``t``:

1. pick a training scenario and a rollout seed from ``(seed, t)`` alone (no RNG state to save);
2. ``ask`` the ES core for ``B`` mirrored candidates ``θ + σ ε_k``;
3. simulate all ``B`` candidates as one batched rollout of that scenario, every environment with
   the *same* rollout seed (common random numbers: spawn jitter and order are identical, so the
   fitness differences come from the candidates alone);
4. fitness_k = ``R_α`` of environment k; ``tell`` the core, which shapes and steps.

Warm start (no expert knowledge, DESIGN §9): :func:`~model.training.warm_start.pass_through_fit`
fits the RFU to return ``v̄`` unchanged, so iteration 0 behaves as the baseline ``π^b``. Starting from IL weights is a
separate, labelled variant (``init="il"`` in the saved config, method ``rl-es-from-il``).

Backends evaluate step 3: :class:`InProcessEvaluator` (default) or, in :mod:`model.training.rl_ray`, Ray
actors that each hold a replica of the ES state, regenerate their share of the perturbations
from ``(seed, t, k)`` and receive only the fitness vector to apply the same ``tell``.

A run directory holds::

    OUT/checkpoint/latest.json, round-NNNN.pt   ES state, config, history (atomic, checksummed)
    OUT/history.json                              config, reference scores, one report per iteration
    OUT/rl_convergence.png                        R_0 / R_∞ per iteration (paper Fig. RLConv)
    OUT/model.safetensors, model.json             the current θ as a model (:func:`model.weights.save`)
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from model.grnn import GRNN, GRNNConfig, fill_parameters, parameter_vector
from model.policies import policy_factory
from model.policy import LearnedPolicy
from model.training.checkpoints import CHECKPOINT_DIR, read_checkpoint, write_checkpoint
from model.training.es import ESConfig, ESState, ask, from_state_dict, init_state, lr_at, state_dict, tell
from model.training.plots import plot_evolution
from model.training.scenarios import Worlds, with_horizon
from model.training.warm_start import pass_through_fit
from model.weights import ModelMeta, save
from sim.episode import EpisodeConfig, rollout
from sim.files import atomic_write
from sim.maps import Scenario
from sim.metrics import soft_min, validation_scores
from sim.world import World

# A candidate whose episode has no finite reward (no eligible agent, or an agent left where SD
# is infinite) ranks below every finite one; ranks are all the utilities see.
WORST = -1e9


@dataclass(frozen=True, kw_only=True)
class RLConfig:
    """Settings of an ES run; saved with its checkpoints and weights.

    Attributes:
        iterations: ES iterations (the paper does not say how many; η switches at 5,000).
        es: the ES core's settings. Our defaults differ from ``ESConfig``'s in two recorded
            ways: ``population = 20`` (10 mirrored pairs; the batched simulator makes the
            second ten nearly free, and they halve the variance of the step) and the α
            curriculum ``α_t = 0.01 t`` capped at 30 (the paper's step 0.01, taken every
            iteration, so the reward reaches the soft-min within a run of a few thousand).
        horizon: steps per rollout; None keeps each scenario's own (500).
        validate_every: iterations between scores of θ on the validation scenarios.
        validation_runs: seeds per validation scenario (seeds ``validation_seed + k``).
        validation_seed: first validation seed (fixed, so that scores are comparable).
        checkpoint_every: iterations between checkpoints (a kill loses at most this many).
        init: ``"pass-through"`` (the RFU fitted to return ``v̄``), ``"random"`` or ``"il"``.
        warm_steps: Adam steps of the pass-through fit.
        seed: the run's seed (scenario choice, rollout seeds, perturbations, initial weights).
    """

    iterations: int = 3000
    es: ESConfig = ESConfig(population=20, alpha_step=0.01, alpha_every=1, alpha_max=30.0)
    horizon: int | None = None
    validate_every: int = 50
    validation_runs: int = 2
    validation_seed: int = 20_000
    checkpoint_every: int = 10
    init: str = "pass-through"
    warm_steps: int = 400
    seed: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("es", "init") or (f.name == "horizon" and value is None):
                continue
            if not isinstance(value, int) or isinstance(value, bool) or (value < 1 and f.name not in ("seed", "warm_steps")):
                raise ValueError(f"{f.name} must be a positive integer, got {value!r}")
        if self.init not in ("pass-through", "random", "il"):
            raise ValueError(f"init must be 'pass-through', 'random' or 'il', got {self.init!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> RLConfig:
        es = dict(d["es"])
        es["betas"] = tuple(es["betas"])
        return cls(**{**d, "es": ESConfig(**es)})


@dataclass(frozen=True)
class Job:
    """What one iteration simulates: scenario ``scenario`` of the training set, ``seed`` for every
    environment, rewards at ``alpha``."""

    iteration: int
    scenario: int
    seed: int
    alpha: float


def job_for(config: RLConfig, iteration: int, n_scenarios: int, alpha: float) -> Job:
    """The iteration's scenario and rollout seed, a pure function of ``(config.seed, iteration)``."""
    rng = np.random.default_rng([config.seed, iteration, 0x5EED])
    return Job(iteration, int(rng.integers(n_scenarios)), int(rng.integers(2**31 - 1)), alpha)


def reward(agent_f: np.ndarray, alpha: float) -> float:
    """``R_α`` of one episode; :data:`WORST` where it is not finite."""
    r = float(soft_min(torch.as_tensor(agent_f, dtype=torch.float64), alpha))
    return r if math.isfinite(r) else WORST


class Evaluator(Protocol):
    """Simulates one iteration: the fitness of every candidate of ``ask(state, config.es)``."""

    def __call__(self, state: ESState, job: Job) -> tuple[torch.Tensor, dict]:
        """Returns ``(fitness [B] float64, stats)``; ``stats`` has means of R_0 / R_∞ over B."""
        ...

    def tell(self, state: ESState, fitness: torch.Tensor) -> None:
        """Observe the step the driver took from ``state`` (replicas update themselves; no-op in process)."""
        ...


def population_fitness(net: GRNN, world: World, scenario: Scenario, candidates: torch.Tensor, seed: int,
                       alpha: float, episode: EpisodeConfig = EpisodeConfig()) -> tuple[torch.Tensor, list]:
    """Roll out ``P`` candidates as one batch (all with ``seed``); fitness ``R_α`` per candidate.

    Environments of one rollout are independent bit for bit, so any split of the population
    over workers gives the same fitness as the whole batch.

    Returns:
        ``(fitness [P] float64, metrics)``, metrics one :class:`~sim.metrics.EpisodeMetrics` per candidate.
    """
    policy = LearnedPolicy(world, net, vectors=candidates)
    result = rollout(world, scenario, policy, [seed] * len(candidates), episode)
    fitness = torch.tensor([reward(f, alpha) for f in result.agent_f], dtype=torch.float64)
    return fitness, result.metrics


class InProcessEvaluator:
    """The default backend: the whole population as one batched simulation in this process."""

    def __init__(self, net: GRNN, scenarios: Sequence[Scenario], config: RLConfig):
        self.net, self.config = net, config
        self.scenarios = [with_horizon(s, config.horizon) for s in scenarios]
        self.worlds = Worlds(self.scenarios)

    def __call__(self, state: ESState, job: Job) -> tuple[torch.Tensor, dict]:
        _, candidates = ask(state, self.config.es)
        fitness, metrics = population_fitness(self.net, self.worlds[job.scenario], self.scenarios[job.scenario],
                                              candidates, job.seed, job.alpha)
        return fitness, validation_scores(metrics)

    def tell(self, state: ESState, fitness: torch.Tensor) -> None:
        pass


@dataclass
class RLState:
    """Everything a run needs to continue (the ES state carries θ, t, α and the seed)."""

    es: ESState
    history: list[dict] = field(default_factory=list)
    reference: dict = field(default_factory=dict)
    validation: list[dict] = field(default_factory=list)


@dataclass
class Hooks:
    """Observers of the loop: ``on_iteration(state, report)`` after each iteration, in order."""

    on_iteration: list[Callable[[RLState, dict], None]] = field(default_factory=list)
    on_phase: Callable[[int, str], None] | None = None


def validate(net: GRNN, theta: torch.Tensor | None, scenarios: Sequence[Scenario], worlds: Worlds,
             config: RLConfig, policy: str = "learned") -> dict:
    """R_0 / R_∞ (means and stds over scenarios × runs, finite episodes) of θ, or a reference."""
    seeds = [config.validation_seed + k for k in range(config.validation_runs)]
    models = {}
    if policy == "learned":  # only then: a new GRNN draws its initial weights from torch's global RNG
        models["learned"] = probe = GRNN(net.config)
        fill_parameters(probe, theta)
    _, factory = policy_factory(policy, models.get)
    metrics = []
    for i, scenario in enumerate(scenarios):
        world = worlds[i]
        metrics += rollout(world, with_horizon(scenario, config.horizon), factory(world), seeds).metrics
    return validation_scores(metrics)


def initial_state(net: GRNN, train_scenarios: Sequence[Scenario], config: RLConfig) -> RLState:
    """θ₀ from ``config.init`` (``"il"``: the net passed in already holds the IL weights)."""
    if config.init == "pass-through":
        pass_through_fit(net, train_scenarios, config.warm_steps, config.seed)
    return RLState(es=init_state(parameter_vector(net), config.es, seed=config.seed))


def run_iteration(state: RLState, evaluator: Evaluator, n_scenarios: int, config: RLConfig) -> dict:
    """One ES iteration on one training scenario; advances ``state.es``. Returns its report."""
    es = state.es
    job = job_for(config, es.iteration, n_scenarios, es.alpha)
    start = time.perf_counter()
    fitness, stats = evaluator(es, job)
    eps, _ = ask(es, config.es)
    state.es = tell(es, config.es, eps, fitness)
    evaluator.tell(es, fitness)
    finite = fitness[fitness > WORST / 2]
    report = {"iteration": es.iteration, "scenario": job.scenario, "seed": job.seed, "alpha": es.alpha,
              "lr": lr_at(config.es, es.iteration), "reward_mean": float(finite.mean()) if len(finite) else float("nan"),
              "reward_max": float(finite.max()) if len(finite) else float("nan"),
              "nonfinite": int(len(fitness) - len(finite)), "R0_train": stats["R0"], "Rinf_train": stats["Rinf"],
              "collisions": int(stats["collisions"]), "wall_s": time.perf_counter() - start}
    state.history.append(report)
    return report


def train(net: GRNN, train_scenarios: Sequence[Scenario], validation: Sequence[Scenario], config: RLConfig,
          state: RLState | None = None, evaluator: Evaluator | None = None, hooks: Hooks = Hooks(),
          reference: bool = True) -> RLState:
    """Run iterations ``state.es.iteration .. config.iterations − 1`` (fresh when ``state`` is None).

    Args:
        net: gives the architecture (and, for ``init="il"``, the starting weights).
        validation: held-out scenarios θ is scored on every ``validate_every`` iterations (and at
            the end); kept apart from both the training and the test set.
        evaluator: the backend; default :class:`InProcessEvaluator`.
        reference: score the baseline (and, for the plot only, the expert) on ``validation`` once.
    """
    if not train_scenarios or not validation:
        raise ValueError("ES needs at least one training and one validation scenario")
    phase = hooks.on_phase or (lambda t, text: None)
    if state is None:
        phase(0, f"warm start ({config.init})")
        state = initial_state(net, train_scenarios, config)
    evaluator = evaluator or InProcessEvaluator(net, train_scenarios, config)
    val_worlds = Worlds(validation)
    if reference and not state.reference:
        phase(state.es.iteration, "reference scores (baseline, expert)")
        state.reference = {p: validate(net, None, validation, val_worlds, config, p) for p in ("baseline", "expert")}
    while state.es.iteration < config.iterations:
        t = state.es.iteration
        if t % config.validate_every == 0 and not any(v["iteration"] == t for v in state.validation):
            phase(t, "validate")
            state.validation.append({"iteration": t, **validate(net, state.es.theta, validation, val_worlds, config)})
        report = run_iteration(state, evaluator, len(train_scenarios), config)
        if state.es.iteration == config.iterations:
            phase(state.es.iteration, "validate")
            state.validation.append({"iteration": state.es.iteration,
                                     **validate(net, state.es.theta, validation, val_worlds, config)})
        for hook in hooks.on_iteration:
            hook(state, report)
    return state


# --- persistence -----------------------------------------------------------------------------

def save_checkpoint(directory: str | os.PathLike, state: RLState, config: RLConfig, architecture: GRNNConfig) -> Path:
    payload = {"es": state_dict(state.es), "config": json.dumps(config.to_dict()),
               "architecture": architecture.to_dict(), "history": json.dumps(state.history),
               "reference": json.dumps(state.reference), "validation": json.dumps(state.validation)}
    return write_checkpoint(directory, state.es.iteration, payload)


def load_checkpoint(directory: str | os.PathLike) -> tuple[RLState, RLConfig, GRNNConfig]:
    """The state to continue from, its config and architecture (checksum verified)."""
    payload = read_checkpoint(directory)
    state = RLState(es=from_state_dict(payload["es"]), history=json.loads(payload["history"]),
                    reference=json.loads(payload["reference"]), validation=json.loads(payload["validation"]))
    return state, RLConfig.from_dict(json.loads(payload["config"])), GRNNConfig(**payload["architecture"])


def output_hooks(out: str | os.PathLike, config: RLConfig, net: GRNN, dataset: str, radius: float,
                 v_max: float) -> list[Callable[[RLState, dict], None]]:
    """``on_iteration`` hooks that keep ``out`` (see the module docstring)."""
    out = Path(out)
    method = "rl-es-from-il" if config.init == "il" else "rl-es"

    def files(state: RLState, report: dict) -> None:
        t = state.es.iteration
        if t % config.checkpoint_every and t != config.iterations:
            return
        save_checkpoint(out / CHECKPOINT_DIR, state, config, net.config)
        record = {"config": config.to_dict(), "dataset": dataset, "reference": state.reference,
                  "validation": state.validation, "iterations": state.history}
        atomic_write(out / "history.json", (json.dumps(record, allow_nan=True) + "\n").encode())
        plot_evolution(state.validation, state.history, state.reference, out / "rl_convergence.png")
        model = GRNN(net.config)
        fill_parameters(model, state.es.theta)
        last = state.validation[-1] if state.validation else {}
        metrics = {k: last[k] for k in ("R0", "Rinf", "R0_std", "Rinf_std") if k in last}
        save(out, model, ModelMeta(radius=radius, v_max=v_max, dataset=dataset, method=method, iterations=t,
                                   rounds=t, metrics={**metrics, "validated_at": last.get("iteration", 0)},
                                   config=config.to_dict()))

    return [files]
