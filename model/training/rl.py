"""Reinforcement learning of the rule by evolution strategies (paper §IV-C Alg. 1, DESIGN §9).

No expert anywhere: the only signal is the congestion reward ``R_α`` (DESIGN §8) of rollouts.
One iteration ``t``:

1. pick ``scenarios_per_iteration`` training scenarios and their rollout seeds from ``(seed, t)``
   alone (no RNG state to save), stratified over families and the curriculum's size buckets
   (:mod:`model.training.rl_jobs`);
2. ``ask`` the ES core for ``B`` mirrored candidates ``θ + σ ε_k``;
3. per scenario, simulate all ``B`` candidates as one batched rollout, every environment with
   that scenario's seed (common random numbers: spawn jitter and order are identical, so the
   fitness differences come from the candidates alone);
4. fitness_k = mean over the scenarios of the centred rank of candidate k's ``R_α``
   (:func:`~model.training.rl_jobs.combine`; a scenario no candidate scores is skipped and
   reported); ``tell`` the core, which shapes and steps.

Schedules (:func:`es_schedule`): unless given, α rises linearly to its cap 30 by half the run
and η drops from 2e-4 to 2e-5 at 4/5 of it, so a run of any length sees both. Validation every
``validate_every`` iterations scores θ and :mod:`model.training.selection` keeps the best that
does no harm against the baseline; that θ is what the directory ships.

Warm start (no expert knowledge, DESIGN §9): :func:`~model.training.warm_start.pass_through_fit`
fits the RFU to return ``v̄`` unchanged, so iteration 0 behaves as the baseline ``π^b``. Starting from IL weights is a
separate, labelled variant (``init="il"`` in the saved config, method ``rl-es-from-il``).
Continuing from the weights of an earlier pure ES run (``init="rl"``, e.g. the v1 rule on the
new sets) stays pure RL: no expert ever shaped those weights; the source is ``init_from``.

With a guard (``config.guard``, the rule the run is to replace) selection also keeps the
shipped θ within 0.02 of it in every validation family, and ``config.guard_weight`` makes step 4
weigh the scenarios where the candidates are behind it (:mod:`model.training.rl_guard`).

Backends evaluate step 3: :class:`InProcessEvaluator` (default) or, in :mod:`model.training.rl_ray`, Ray
actors that each hold a replica of the ES state, regenerate their share of the perturbations
from ``(seed, t, k)`` and receive only the fitness vector to apply the same ``tell``.

A run directory (written by the hooks of :mod:`model.training.rl_files`) holds::

    OUT/checkpoint/latest.json, round-NNNN.pt   ES state, config, history (atomic, checksummed)
    OUT/history.json                              config, reference scores, one report per iteration
    OUT/rl_convergence.png                        R_0 / R_∞ per iteration (paper Fig. RLConv)
    OUT/model.safetensors, model.json             the selected θ (best validation, do-no-harm) as a model
    OUT/best/model.safetensors, model.json        the same selected θ, kept under its own name
                                                  (the last θ lives in the checkpoint, for resume)

The expert is never built on this path: the reference scores are the baseline's (an expert line
on the plot is opt-in, ``train(references=("baseline", "expert"))``, for road maps only).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Protocol

import numpy as np
import torch

from model.grnn import GRNN, fill_parameters, parameter_vector
from model.policies import policy_factory
from model.policy import LearnedPolicy
from model.training.es import ESConfig, ESState, ask, init_state, lr_at, tell
from model.training.rl_jobs import WORST, Job, Stage, buckets, check_curriculum, combine, default_curriculum
from model.training.rl_jobs import job_for as _job_for
from model.training.rl_guard import GuardedEvaluator
from model.training.rl_guard import weights as guard_weights
from model.training.scenarios import Worlds, with_horizon
from model.training.selection import select
from model.training.warm_start import pass_through_fit
from sim.episode import EpisodeConfig, rollout
from sim.maps import Scenario
from sim.metrics import soft_min, validation_scores
from sim.world import World

ALPHA_MAX = 30.0


def es_schedule(iterations: int, population: int = 20) -> ESConfig:
    """The ES settings a run of ``iterations`` defaults to.

    ``population = 20`` (10 mirrored pairs: the batched simulator makes the second ten nearly
    free and they halve the variance of the step); α rises by ``30 / (iterations / 2)`` every
    iteration to its cap 30 at half the run (the paper's "increase α" toward the soft-min, its
    0.01 step scaled so a run of any length gets there and then trains at the cap); η drops to
    the paper's 2e-5 at 4/5 of the run (the paper's drop at 5000 of an unstated total).
    """
    return ESConfig(population=population, alpha_step=ALPHA_MAX / max(1, iterations // 2), alpha_every=1,
                    alpha_max=ALPHA_MAX, lr_switch=(4 * iterations) // 5)


@dataclass(frozen=True, kw_only=True)
class RLConfig:
    """Settings of an ES run; saved with its checkpoints and weights.

    Attributes:
        iterations: ES iterations (the paper does not say how many).
        es: the ES core's settings; None: :func:`es_schedule` of ``iterations`` (resolved here,
            so the saved config holds the numbers and a resumed, lengthened run keeps them).
        scenarios_per_iteration: training scenarios each candidate is scored on per iteration.
        curriculum: stages over map size and crowd (:class:`~model.training.rl_jobs.Stage`);
            None: :func:`~model.training.rl_jobs.default_curriculum` of ``iterations``.
        horizon: steps per rollout; None keeps each scenario's own (500).
        validate_every: iterations between scores of θ on the validation scenarios.
        validation_runs: seeds per validation scenario (seeds ``validation_seed + k``).
        validation_seed: first validation seed (fixed, so that scores are comparable).
        checkpoint_every: iterations between checkpoints (a kill loses at most this many).
        init: ``"pass-through"`` (the RFU fitted to return ``v̄``), ``"random"``, ``"il"`` (IL
            weights: the labelled variant) or ``"rl"`` (the weights of an earlier pure ES run).
        init_from: the model directory the ``"il"`` / ``"rl"`` weights came from.
        warm_steps: Adam steps of the pass-through fit.
        seed: the run's seed (scenario choice, rollout seeds, perturbations, initial weights).
        guard: a model directory (the rule this run is to replace, e.g. ``models/rl``): scored
            once on the validation episodes, and the shipped θ is one that falls behind it by
            at most :data:`~model.training.selection.FAMILY_MARGIN` in every family where any
            validation does (:func:`~model.training.selection.select`); None: no guard.
        guard_weight: λ ≥ 0; above 0 the guard is also rolled out on every training scenario
            and a scenario where the candidates are behind it counts ``1 + λ`` times in the
            fitness (:mod:`model.training.rl_guard`); needs ``guard``.
    """

    iterations: int = 3000
    es: ESConfig | None = None
    scenarios_per_iteration: int = 4
    curriculum: tuple[Stage, ...] | None = None
    horizon: int | None = None
    validate_every: int = 50
    validation_runs: int = 2
    validation_seed: int = 20_000
    checkpoint_every: int = 10
    init: str = "pass-through"
    init_from: str | None = None
    warm_steps: int = 400
    seed: int = 0
    guard: str | None = None
    guard_weight: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("es", "init", "init_from", "curriculum", "guard", "guard_weight") or (
                    f.name == "horizon" and value is None):
                continue
            if not isinstance(value, int) or isinstance(value, bool) or (value < 1 and f.name not in ("seed", "warm_steps")):
                raise ValueError(f"{f.name} must be a positive integer, got {value!r}")
        if self.init not in ("pass-through", "random", "il", "rl"):
            raise ValueError(f"init must be 'pass-through', 'random', 'il' or 'rl', got {self.init!r}")
        if not isinstance(self.guard_weight, (int, float)) or isinstance(self.guard_weight, bool) or not (
                math.isfinite(self.guard_weight) and self.guard_weight >= 0):
            raise ValueError(f"guard_weight must be a finite number ≥ 0, got {self.guard_weight!r}")
        if self.guard_weight and self.guard is None:
            raise ValueError("guard_weight needs a guard: the rule whose rollouts weigh the scenarios")
        if self.es is None:
            object.__setattr__(self, "es", es_schedule(self.iterations))
        stages = default_curriculum(self.iterations) if self.curriculum is None else tuple(self.curriculum)
        check_curriculum(stages)
        object.__setattr__(self, "curriculum", stages)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> RLConfig:
        es = dict(d["es"])
        es["betas"] = tuple(es["betas"])
        stages = tuple(Stage(**s) for s in d["curriculum"])
        return cls(**{**d, "es": ESConfig(**es), "curriculum": stages})


def job_for(config: RLConfig, iteration: int, scenarios: Sequence[Scenario], alpha: float) -> Job:
    """The iteration's scenarios and rollout seeds, a pure function of ``(config, iteration, scenarios)``."""
    return _job_for(config.seed, iteration, [s.family or "" for s in scenarios],
                    buckets(scenarios, config.curriculum), config.curriculum, config.scenarios_per_iteration, alpha)


def reward(agent_f: np.ndarray, alpha: float) -> float:
    """``R_α`` of one episode; :data:`WORST` where it is not finite."""
    r = float(soft_min(torch.as_tensor(agent_f, dtype=torch.float64), alpha))
    return r if math.isfinite(r) else WORST


class Evaluator(Protocol):
    """Simulates one iteration: the fitness of every candidate of ``ask(state, config.es)``."""

    def __call__(self, state: ESState, job: Job) -> tuple[torch.Tensor, dict]:
        """Returns ``(rewards [S, B] float64, stats)``: ``R_α`` of candidate k on the job's scenario j
        (:func:`population_fitness`); ``stats`` has means of R_0 / R_∞ over all S × B episodes."""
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


def job_rewards(net: GRNN, worlds: Worlds, scenarios: Sequence[Scenario], candidates: torch.Tensor,
                job: Job) -> tuple[torch.Tensor, list]:
    """:func:`population_fitness` of ``candidates [P, n]`` on each of the job's scenarios, each with its seed.

    Returns:
        ``(rewards [S, P] float64, metrics)``, metrics of all S × P episodes, scenario-major.
    """
    rows, metrics = [], []
    for index, seed in zip(job.scenarios, job.seeds):
        fitness, m = population_fitness(net, worlds[index], scenarios[index], candidates, seed, job.alpha)
        rows.append(fitness)
        metrics += m
    return torch.stack(rows), metrics


class InProcessEvaluator:
    """The default backend: the whole population as one batched simulation in this process."""

    def __init__(self, net: GRNN, scenarios: Sequence[Scenario], config: RLConfig):
        self.net, self.config = net, config
        self.scenarios = [with_horizon(s, config.horizon) for s in scenarios]
        self.worlds = Worlds(self.scenarios)

    def __call__(self, state: ESState, job: Job) -> tuple[torch.Tensor, dict]:
        _, candidates = ask(state, self.config.es)
        rewards, metrics = job_rewards(self.net, self.worlds, self.scenarios, candidates, job)
        return rewards, validation_scores(metrics)

    def tell(self, state: ESState, fitness: torch.Tensor) -> None:
        pass


@dataclass
class RLState:
    """Everything a run needs to continue (the ES state carries θ, t, α and the seed)."""

    es: ESState
    history: list[dict] = field(default_factory=list)
    reference: dict = field(default_factory=dict)
    validation: list[dict] = field(default_factory=list)
    best: dict | None = None  # selection.select's verdict over ``validation``
    best_theta: torch.Tensor | None = None  # θ of ``best["iteration"]``, ``[P]``


@dataclass
class Hooks:
    """Observers of the loop: ``on_iteration(state, report)`` after each iteration, in order."""

    on_iteration: list[Callable[[RLState, dict], None]] = field(default_factory=list)
    on_phase: Callable[[int, str], None] | None = None


def validate(net: GRNN, theta: torch.Tensor | None, scenarios: Sequence[Scenario], worlds: Worlds,
             config: RLConfig, policy: str = "learned") -> dict:
    """R_0 / R_∞ (means and stds over scenarios × runs, finite episodes) of θ, or a reference.

    ``per_scenario`` holds ``{"name", "family", "R0", "Rinf"}`` per scenario (finite means over its seeds,
    NaN where none is finite), what the do-no-harm check compares.
    """
    seeds = [config.validation_seed + k for k in range(config.validation_runs)]
    models = {}
    if policy == "learned":  # only then: a new GRNN draws its initial weights from torch's global RNG
        models["learned"] = probe = GRNN(net.config)
        fill_parameters(probe, theta)
    # Without a learned θ, names resolve as everywhere else (a model directory loads: the guard).
    _, factory = policy_factory(policy, models.get if models else None)
    metrics, per_scenario = [], []
    for i, scenario in enumerate(scenarios):
        world = worlds[i]
        episodes = rollout(world, with_horizon(scenario, config.horizon), factory(world), seeds).metrics
        metrics += episodes
        scores = validation_scores(episodes)
        per_scenario.append({"name": scenario.name, "family": scenario.family or "", "R0": scores["R0"],
                             "Rinf": scores["Rinf"]})
    return {**validation_scores(metrics), "per_scenario": per_scenario}


def initial_state(net: GRNN, train_scenarios: Sequence[Scenario], config: RLConfig) -> RLState:
    """θ₀ from ``config.init`` (``"il"``, ``"rl"``: the net passed in already holds the weights)."""
    if config.init == "pass-through":
        pass_through_fit(net, train_scenarios, config.warm_steps, config.seed)
    return RLState(es=init_state(parameter_vector(net), config.es, seed=config.seed))


def _finite_mean(x: torch.Tensor) -> float:
    finite = x[x > WORST / 2]
    return float(finite.mean()) if len(finite) else float("nan")


def run_iteration(state: RLState, evaluator: Evaluator, train_scenarios: Sequence[Scenario], config: RLConfig) -> dict:
    """One ES iteration on the job's training scenarios; advances ``state.es``. Returns its report.

    The report's ``reward_mean`` is the mean over scored scenarios of the candidates' mean finite
    ``R_α``; ``reward_max`` the best candidate's mean over them; ``skipped`` names the
    scenarios no candidate scored (left out of the fitness, never silently).
    """
    es = state.es
    job = job_for(config, es.iteration, train_scenarios, es.alpha)
    start = time.perf_counter()
    rewards, stats = evaluator(es, job)
    guard = stats.get("guard_rewards")
    if config.guard_weight and guard is None:
        raise ValueError("guard_weight is set but the evaluator does not roll out the guard")
    weights = None if guard is None else guard_weights(rewards, torch.tensor(guard, dtype=torch.float64),
                                                       config.guard_weight)
    fitness, skipped = combine(rewards, weights)
    eps, _ = ask(es, config.es)
    state.es = tell(es, config.es, eps, fitness)
    evaluator.tell(es, fitness)
    scored = [j for j in range(len(job.scenarios)) if j not in skipped]
    per_candidate = [_finite_mean(rewards[scored, k]) for k in range(rewards.shape[1])] if scored else []
    finite_means = [r for r in per_candidate if math.isfinite(r)]
    report = {"iteration": es.iteration, "scenarios": [train_scenarios[i].name for i in job.scenarios],
              "seeds": list(job.seeds), "alpha": es.alpha, "lr": lr_at(config.es, es.iteration),
              "reward_mean": float(np.mean([_finite_mean(rewards[j]) for j in scored])) if scored else float("nan"),
              "reward_max": max(finite_means) if finite_means else float("nan"),
              "reward_per_scenario": [_finite_mean(rewards[j]) for j in range(len(job.scenarios))],
              "skipped": [train_scenarios[job.scenarios[j]].name for j in skipped],
              "nonfinite": int((rewards <= WORST / 2).sum()), "R0_train": stats["R0"], "Rinf_train": stats["Rinf"],
              "collisions": int(stats["collisions"]), "wall_s": time.perf_counter() - start}
    if guard is not None:  # the guard's R_α per scenario and which scenarios the step leaned on
        report |= {"guard_reward_per_scenario": guard, "behind_guard": [j for j in range(len(guard)) if weights[j] > 1]}
    if skipped:
        report["note"] = (f"{len(skipped)} of {len(job.scenarios)} scenarios skipped: no candidate has a finite "
                          "reward there (no eligible agent, or R = -inf)")
    state.history.append(report)
    return report


def _validate_and_select(state: RLState, net: GRNN, validation: Sequence[Scenario], worlds: Worlds,
                         config: RLConfig) -> None:
    """Score θ_t, append it to ``state.validation`` and update the selected best (and its θ)."""
    t = state.es.iteration
    state.validation.append({"iteration": t, **validate(net, state.es.theta, validation, worlds, config)})
    baseline = state.reference.get("baseline", {}).get("per_scenario")
    guard = state.reference.get("guard", {}).get("per_scenario") if config.guard else None
    state.best = select(state.validation, baseline, guard)
    if state.best is not None and state.best["iteration"] == t:
        state.best_theta = state.es.theta.clone()


def train(net: GRNN, train_scenarios: Sequence[Scenario], validation: Sequence[Scenario], config: RLConfig,
          state: RLState | None = None, evaluator: Evaluator | None = None, hooks: Hooks = Hooks(),
          reference: bool = True, references: Sequence[str] = ("baseline",)) -> RLState:
    """Run iterations ``state.es.iteration .. config.iterations − 1`` (fresh when ``state`` is None).

    Args:
        net: gives the architecture (and, for ``init="il"`` or ``"rl"``, the starting weights).
        validation: held-out scenarios θ is scored on every ``validate_every`` iterations (and at
            the end); kept apart from both the training and the test set.
        evaluator: the backend; default :class:`InProcessEvaluator`, or with ``config.guard_weight``
            :class:`~model.training.rl_guard.GuardedEvaluator` (the guard rolled out beside the candidates).
        reference: score ``references`` on ``validation`` once (the baseline's scores are what
            do-no-harm compares with).
        references: the reference policies (``config.guard``, where set, is scored beside them
            as ``reference["guard"]``); the expert is opt-in (its line on the plot only;
            RL itself never uses it, and it applies to road maps only).
    """
    if not train_scenarios or not validation:
        raise ValueError("ES needs at least one training and one validation scenario")
    phase = hooks.on_phase or (lambda t, text: None)
    if state is None:
        phase(0, f"warm start ({config.init})")
        state = initial_state(net, train_scenarios, config)
    if evaluator is None:
        evaluator = (GuardedEvaluator(net, train_scenarios, config, population_fitness) if config.guard_weight
                     else InProcessEvaluator(net, train_scenarios, config))
    val_worlds = Worlds(validation)
    if reference and not state.reference:
        phase(state.es.iteration, f"reference scores ({', '.join(references)})")
        state.reference = {p: validate(net, None, validation, val_worlds, config, p) for p in references}
    if config.guard and "guard" not in state.reference:
        phase(state.es.iteration, f"guard scores ({config.guard})")
        state.reference["guard"] = {"model": config.guard,
                                    **validate(net, None, validation, val_worlds, config, config.guard)}
    while state.es.iteration < config.iterations:
        t = state.es.iteration
        if t % config.validate_every == 0 and not any(v["iteration"] == t for v in state.validation):
            phase(t, "validate")
            _validate_and_select(state, net, validation, val_worlds, config)
        report = run_iteration(state, evaluator, train_scenarios, config)
        if state.es.iteration == config.iterations:
            phase(state.es.iteration, "validate")
            _validate_and_select(state, net, validation, val_worlds, config)
        for hook in hooks.on_iteration:
            hook(state, report)
    return state
