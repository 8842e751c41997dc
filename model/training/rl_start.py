"""How a new ES run starts (:func:`model.training.runs.evolution` calls it): the resolved
config and the starting net, from the request's ``init`` (pass-through, random, or a model's
weights: pure RL or the labelled from-IL variant), ``period`` (a timed rule; from a static
model its phase weights start at zero) and ``curriculum``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import torch

from model.grnn import GRNN, GRNNConfig, with_period
from model.training.rl import RLConfig, es_schedule
from model.training.rl_jobs import all_sizes_curriculum
from model.training.errors import RunError
from model.weights import WeightsError, load

if TYPE_CHECKING:  # runs calls this module; at run time the request is only read
    from model.training.runs import EvolutionRequest


def fresh_evolution(request: EvolutionRequest) -> tuple[RLConfig, GRNN]:
    """Config and starting net of a new ES run (``init``, ``period``, ``curriculum`` resolved)."""
    es = es_schedule(request.iterations or RLConfig().iterations)
    if request.population is not None:
        es = replace(es, population=request.population)
    if request.lr is not None:
        es = replace(es, lr=request.lr, lr_after=min(request.lr, es.lr_after))
    options = {k: v for k, v in {"iterations": request.iterations, "seed": request.seed, "horizon": request.horizon,
                                 "scenarios_per_iteration": request.scenarios_per_iteration,
                                 "validation_runs": request.validation_runs}.items() if v is not None}
    if request.guard is not None:
        try:  # refused now, not after the warm start and the reference scores
            load(request.guard)
        except WeightsError as err:
            raise RunError(request.guard, str(err)) from None
        options["guard"] = str(request.guard)
    if request.guard_weight is not None:
        options["guard_weight"] = request.guard_weight
    try:
        RLConfig(**options)  # refuse a bad guard_weight (or one without a guard) before loading anything
    except ValueError as err:
        raise RunError(None, str(err)) from None
    if request.curriculum not in ("staged", "all"):
        raise RunError(None, f"curriculum must be 'staged' or 'all', got {request.curriculum!r}")
    if request.curriculum == "all":
        options["curriculum"] = all_sizes_curriculum()
    if request.init not in ("pass-through", "random"):
        try:
            net, meta = load(request.init)
        except WeightsError as err:
            raise RunError(request.init, str(err)) from None
        # Weights that only ES ever shaped keep the run pure RL; anything an expert taught
        # (IL, or ES started from IL) makes it the labelled from-IL variant.
        init = "rl" if meta.method == "rl-es" else "il"
        return RLConfig(es=es, init=init, init_from=str(request.init), **options), _timed(net, request)
    config = RLConfig(es=es, init=request.init, **options)
    if config.init == "random":
        torch.manual_seed(config.seed)
    return config, GRNN(GRNNConfig(period=request.period))


def _timed(net: GRNN, request: EvolutionRequest) -> GRNN:
    """The starting net with the requested period: a static one gains zero phase weights."""
    if request.period is None or net.config.period == request.period:
        return net
    if net.config.timed:
        raise RunError(request.init, f"a timed rule of period {net.config.period} cannot be retrained with "
                                     f"period {request.period}; start from a static rule or keep its period")
    try:
        return with_period(net, request.period)
    except ValueError as err:
        raise RunError(None, f"period: {err}") from None
