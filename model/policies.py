"""Every policy by name: the one place that turns ``baseline``, ``expert``, a model directory or
a registered model id into a policy (the CLI, the viewer, the service and training validation).

Names resolve in this order:

- ``baseline`` → ``π^b`` (:class:`~sim.rules.BaselinePolicy`), ``expert`` → ``π*``
  (:class:`~sim.rules.ExpertPolicy`, road maps only);
- with ``models`` (a lookup ``name -> GRNN | None``, e.g. the service's registry or
  ``{"learned": net}.get`` in training), a name it knows → :class:`~model.policy.LearnedPolicy`
  of that net. A caller with a registry names models, never paths: a request must not make the
  service read an arbitrary directory;
- without ``models``, a directory holding a saved model (``models/il``) → its learned policy.

:func:`policy_factory` also reads ``NAME=TARGET``, which labels a policy (``rl=models/rl``).
Evaluation binds one policy to many worlds, so the factory loads the weights once.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from model.grnn import GRNN
from model.policy import LearnedPolicy
from model.weights import WeightsError, load
from sim.rules import BaselinePolicy, ExpertPolicy, NotARoadMapError
from sim.world import World

Policy = Callable  # (positions [..., 2], goal_ids [...]) -> velocities [..., 2], as in sim.rules
PolicyFactory = Callable[[World], Policy]
Models = Callable[[str], GRNN | None]

BUILTIN: dict[str, PolicyFactory] = {"baseline": BaselinePolicy, "expert": ExpertPolicy}


class PolicyError(ValueError):
    """A name that resolves to no policy, weights that do not load, or (from :func:`policy_for`)
    a policy that cannot run on the world (the expert on a map that is not a road map)."""


def _resolve(target: str, models: Models | None) -> PolicyFactory:
    if target in BUILTIN:
        return BUILTIN[target]
    if models is not None:
        net = models(target)
        if net is None:
            raise PolicyError(f"unknown policy {target!r}: 'baseline', 'expert' or a registered model id")
    elif Path(target).is_dir():
        try:
            net, _meta = load(target)
        except WeightsError as err:
            raise PolicyError(str(err)) from None
    else:
        raise PolicyError(f"unknown policy {target!r}: use baseline, expert or a model directory")
    return lambda world: LearnedPolicy(world, net)


def policy_factory(name: str, models: Models | None = None) -> tuple[str, PolicyFactory]:
    """A policy by name, ready to bind to any number of worlds.

    Args:
        name: ``TARGET`` or ``LABEL=TARGET``; ``TARGET`` as in the module docstring.
        models: the registry to look names up in, instead of directories.

    Returns:
        ``(label, factory)``: the label (``LABEL``, else ``TARGET``) and ``factory(world) -> policy``.
        Binding the expert to a map that is not a road map raises
        :class:`~sim.rules.NotARoadMapError`.

    Raises:
        PolicyError: the target resolves to nothing, or its weights are refused.
    """
    label, _, target = name.partition("=")
    return label, _resolve(target or label, models)


def policy_for(target: str, world: World, models: Models | None = None) -> Policy:
    """The policy ``target`` (no label) bound to ``world``.

    Raises:
        PolicyError: as :func:`policy_factory`, and with the expert's own message where the
            world is not a road map.
    """
    factory = _resolve(target, models)
    try:
        return factory(world)
    except NotARoadMapError as err:
        raise PolicyError(str(err)) from None
