"""A rule between two rules: θ = (1 − w) θ_from + w θ_to (``traffic-rules blend``, DESIGN §9/§12).

Fine-tuning moves a rule toward what its last training saw; averaging its weights with those of
the rule it was tuned from keeps much of the gain while giving back what was lost elsewhere
(weight-space ensembles, Wortsman et al. 2022, "Robust fine-tuning of zero-shot models"). Here
the timed rule was trained from the static one and lost R_∞ in two families while gaining on the
cities; a blend is a one-parameter family of rules between the two, and ``w`` is a choice made
on validation like any other (``docs/DECISIONS.md``).

The two rules must share an architecture, or ``from`` be the static form of a timed ``to``: a
static rule gains zero phase weights (:func:`~model.grnn.with_period`), so ``w = 0`` answers
exactly as the static rule and ``w = 1`` is ``to`` itself. A blend of pure ES rules is pure ES
(``rl-es``): no expert shaped either; otherwise it is the labelled ``rl-es-from-il`` variant.
"""

from __future__ import annotations

import math
import os

from model.grnn import GRNN, fill_parameters, parameter_vector, with_period
from model.weights import ModelMeta, load


def blend(start: str | os.PathLike, end: str | os.PathLike, weight: float) -> tuple[GRNN, ModelMeta]:
    """The rule ``(1 − weight) θ_start + weight θ_end`` and its sidecar.

    Raises:
        ValueError: ``weight`` outside [0, 1], or the two architectures differ (beyond a static
            ``start`` of a timed ``end``).
        WeightsError: a directory does not hold a loadable model.
    """
    if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not (math.isfinite(weight)
                                                                               and 0 <= weight <= 1):
        raise ValueError(f"weight must be a number in [0, 1], got {weight!r}")
    a, meta_a = load(start)
    b, meta_b = load(end)
    if b.config.timed and not a.config.timed:
        a = with_period(a, b.config.period)
    if a.config != b.config:
        raise ValueError(f"{start} and {end} have different architectures ({a.config.to_dict()} vs "
                         f"{b.config.to_dict()}); blend two rules of one architecture, or a static rule "
                         "and the timed rule trained from it")
    if (meta_a.radius, meta_a.v_max) != (meta_b.radius, meta_b.v_max):
        raise ValueError(f"{start} and {end} were trained for other agents (radius, v_max "
                         f"{meta_a.radius, meta_a.v_max} vs {meta_b.radius, meta_b.v_max})")
    theta = (1 - weight) * parameter_vector(a).double() + weight * parameter_vector(b).double()
    net = GRNN(b.config).to(b.param_dtype())
    fill_parameters(net, theta)
    pure = meta_a.method == meta_b.method == "rl-es"
    meta = ModelMeta(radius=meta_b.radius, v_max=meta_b.v_max, dataset=meta_b.dataset,
                     method="rl-es" if pure else "rl-es-from-il", iterations=meta_b.iterations,
                     config={"blend": {"from": str(start), "to": str(end), "weight": weight,
                                       "methods": [meta_a.method, meta_b.method]}})
    return net, meta
