"""Evolution strategies as a pure functional core: ``ask`` → evaluate → ``tell`` (paper Alg. 1).

Salimans et al. 2017 ES with mirrored sampling and the fitness shaping of Wierstra et al. 2014
(NES), in the style of evotorch's ``pgpe_ask`` / ``pgpe_tell``. No simulator, no loop, no I/O:
the caller evaluates the candidates (``sim.metrics.soft_min`` at ``state.alpha``) and hands the
fitness back. Flatten / fill a network with ``model.grnn.parameter_vector`` / ``fill_parameters``.

Noise for iteration ``t`` is drawn from a generator seeded with ``seed * 1_000_003 + t`` (no
``hash()``: it is salted per process), so any worker given ``(seed, t, k)`` regenerates
candidate ``k`` with :func:`perturbation` without receiving ``[B, P]`` tensors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch


@dataclass(frozen=True, kw_only=True)
class ESConfig:
    """Hyper-parameters; defaults are the paper's §V (B=10, σ=0.02, η 2e-4 → 2e-5 at 5000).

    α rises by ``alpha_step`` every ``alpha_every`` iterations (DESIGN §9: *increase*, so the
    reward moves from the mean toward the min); the paper sets no cap, hence ``alpha_max=inf``.
    """

    sigma: float = 0.02
    population: int = 10
    mirrored: bool = True
    lr: float = 2e-4
    lr_after: float = 2e-5
    lr_switch: int = 5000
    alpha_initial: float = 0.0
    alpha_step: float = 0.01
    alpha_every: int = 2000
    alpha_max: float = math.inf
    weight_decay: float = 0.0
    optimizer: str = "sgd"
    betas: tuple[float, float] = (0.9, 0.999)
    adam_eps: float = 1e-8

    def __post_init__(self) -> None:
        if not self.sigma > 0:
            raise ValueError(f"sigma must be > 0, got {self.sigma}")
        if self.population < 2 or (self.mirrored and self.population % 2):
            raise ValueError(f"population must be >= 2 (and even when mirrored), got {self.population}")
        if self.optimizer not in ("sgd", "adam"):
            raise ValueError(f"optimizer must be 'sgd' or 'adam', got {self.optimizer!r}")
        if self.alpha_every < 1 or self.lr_switch < 0:
            raise ValueError("alpha_every must be >= 1 and lr_switch >= 0")


@dataclass(frozen=True)
class ESState:
    """Everything needed to resume: θ, Adam moments (zeros, unused, under SGD), t, α, seed.

    Shapes: ``theta``, ``m``, ``v``: ``[P]``.
    """

    theta: torch.Tensor
    m: torch.Tensor
    v: torch.Tensor
    iteration: int
    alpha: float
    seed: int


def init_state(theta: torch.Tensor, config: ESConfig, seed: int = 0) -> ESState:
    """Fresh state at θ₀ (copied, so later edits of the caller's tensor cannot leak in)."""
    if theta.dim() != 1:
        raise ValueError(f"theta must be [P], got {tuple(theta.shape)}")
    theta = theta.detach().clone()
    return ESState(theta, torch.zeros_like(theta), torch.zeros_like(theta), 0, alpha_at(config, 0), seed)


def lr_at(config: ESConfig, iteration: int) -> float:
    """η_t: ``lr`` before ``lr_switch``, ``lr_after`` from it on."""
    return config.lr if iteration < config.lr_switch else config.lr_after


def alpha_at(config: ESConfig, iteration: int) -> float:
    """α_t = min(α_max, α₀ + step · ⌊t / every⌋)."""
    return min(config.alpha_max, config.alpha_initial + config.alpha_step * (iteration // config.alpha_every))


def _noise(seed: int, iteration: int, num_params: int, config: ESConfig, dtype: torch.dtype) -> torch.Tensor:
    """The base draws of one iteration, ``[B/2, P]`` if mirrored else ``[B, P]``."""
    gen = torch.Generator().manual_seed(seed * 1_000_003 + iteration)
    rows = config.population // 2 if config.mirrored else config.population
    return torch.randn(rows, num_params, generator=gen, dtype=dtype)


def ask(state: ESState, config: ESConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """Sample the population around θ.

    Returns ``(eps, candidates)``, both ``[B, P]``; if mirrored, ``eps[B/2 + j] = -eps[j]``
    (antithetic pairs cancel the baseline term of the estimator). ``candidates = θ + σ eps``.
    """
    base = _noise(state.seed, state.iteration, state.theta.numel(), config, state.theta.dtype)
    eps = torch.cat([base, -base]) if config.mirrored else base
    return eps, state.theta + config.sigma * eps


def perturbation(seed: int, iteration: int, index: int, num_params: int, config: ESConfig,
                 dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """ε_k ``[P]`` of candidate ``index`` at ``iteration``, equal to ``ask(...)[0][index]``."""
    if not 0 <= index < config.population:
        raise IndexError(f"index {index} outside population {config.population}")
    base = _noise(seed, iteration, num_params, config, dtype)
    if not config.mirrored:
        return base[index]
    half = config.population // 2
    return base[index] if index < half else -base[index - half]


def _rank_average(fitness: torch.Tensor, values: torch.Tensor) -> torch.Tensor:
    """Give ``values[r]`` to the fitness of rank r (0 = best); tied fitnesses share their mean.

    Averaging over ties makes the result independent of input order (deterministic, and equal
    fitness never gets unequal credit) while keeping the sum unchanged.
    """
    if fitness.dim() != 1 or fitness.numel() < 1:
        raise ValueError(f"fitness must be [B] with B >= 1, got {tuple(fitness.shape)}")
    if not torch.isfinite(fitness).all():
        raise ValueError("fitness contains NaN or inf")
    f = fitness.to(torch.float64)
    order = torch.argsort(-f, stable=True)
    sorted_f = f[order]
    # Group ids of equal sorted values; mean of values within each group.
    group = torch.cat([torch.zeros(1, dtype=torch.long), (sorted_f[1:] != sorted_f[:-1]).long()]).cumsum(0)
    sums = torch.zeros(int(group[-1]) + 1, dtype=torch.float64).index_add_(0, group, values)
    counts = torch.bincount(group).to(torch.float64)
    out = torch.empty_like(values)
    out[order] = (sums / counts)[group]
    return out


def wierstra_utilities(fitness: torch.Tensor) -> torch.Tensor:
    """NES fitness shaping (Wierstra 2014; paper eq. for u_k), by rank k = 1 (best) … B.

    u_k = max(0, log(B/2+1) − log k) / Σ_j max(0, log(B/2+1) − log j) − 1/B; sums to zero,
    non-increasing in k, invariant to monotone transforms of the fitness.
    Shapes: ``fitness [B]`` → ``[B]`` (float64).
    """
    b = fitness.numel()
    k = torch.arange(1, b + 1, dtype=torch.float64)
    raw = (math.log(b / 2 + 1) - torch.log(k)).clamp(min=0)
    return _rank_average(fitness, raw / raw.sum() - 1.0 / b)


def centered_ranks(fitness: torch.Tensor) -> torch.Tensor:
    """Salimans 2017 shaping: ranks mapped linearly to [0.5 (best), −0.5]. ``[B]`` → ``[B]``."""
    b = fitness.numel()
    values = 0.5 - torch.arange(b, dtype=torch.float64) / max(b - 1, 1)
    return _rank_average(fitness, values)


def tell(state: ESState, config: ESConfig, eps: torch.Tensor, fitness: torch.Tensor) -> ESState:
    """One ascent step from the fitness of ``ask``'s candidates; returns a new state.

    g = (1 / σ) Σ_k u_k ε_k − λ θ (λ = weight decay), the paper's Alg. 1 step without a 1/B:
    the Wierstra utilities are already normalised (their positive part sums to one), so the
    1/B of Salimans' plain-fitness estimator is inside them; a second 1/B would shrink the
    paper's η = 2e-4 by B. SGD: θ ← θ + η_t g, Adam: bias-corrected moments of g. Then t ← t + 1 and α ← α_{t+1}. Never mutates ``state``.
    Shapes: ``eps [B, P]``, ``fitness [B]``.
    """
    b, p = config.population, state.theta.numel()
    if eps.shape != (b, p) or fitness.shape != (b,):
        raise ValueError(f"expected eps [{b}, {p}] and fitness [{b}], "
                         f"got {tuple(eps.shape)} and {tuple(fitness.shape)}")
    u = wierstra_utilities(fitness).to(state.theta.dtype)
    g = (u @ eps) / config.sigma - config.weight_decay * state.theta
    lr = lr_at(config, state.iteration)
    m, v = state.m, state.v
    if config.optimizer == "sgd":
        theta = state.theta + lr * g
    else:
        b1, b2 = config.betas
        t = state.iteration + 1
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        step = (m / (1 - b1 ** t)) / ((v / (1 - b2 ** t)).sqrt() + config.adam_eps)
        theta = state.theta + lr * step
    nxt = state.iteration + 1
    return replace(state, theta=theta, m=m, v=v, iteration=nxt, alpha=alpha_at(config, nxt))


def state_dict(state: ESState) -> dict:
    """Plain dict of tensors / ints / floats, loadable with ``torch.load(weights_only=True)``."""
    return {"theta": state.theta, "m": state.m, "v": state.v,
            "iteration": state.iteration, "alpha": state.alpha, "seed": state.seed}


def from_state_dict(d: dict) -> ESState:
    """Inverse of :func:`state_dict`."""
    return ESState(d["theta"], d["m"], d["v"], int(d["iteration"]), float(d["alpha"]), int(d["seed"]))
