"""The scenario sets a training run works on: a horizon override and lazily built worlds."""

from __future__ import annotations

from collections.abc import Sequence

from sim.maps import Scenario
from sim.world import World


def spread(scenarios: Sequence[Scenario], count: int) -> list[Scenario]:
    """``count`` scenarios spread over families and, within each family, over its sorted list.

    Families take turns (in name order), so their shares differ by at most one; within a family
    the picks are even over its scenarios, first and last included. v2 sets list each family's
    small maps first, so the first ``count`` files of a folder would all be small, and an even
    stride over the whole folder aliases with the seven families. Scenarios without a family
    form one group. The picks keep the order of ``scenarios``.
    """
    scenarios = list(scenarios)
    if count >= len(scenarios):
        return scenarios
    groups: dict[str, list[int]] = {}
    for i, s in enumerate(scenarios):
        groups.setdefault(s.family or "", []).append(i)
    names = sorted(groups)
    quota = dict.fromkeys(names, 0)
    left = count
    while left:
        for name in names:
            if left and quota[name] < len(groups[name]):
                quota[name] += 1
                left -= 1
    picked = []
    for name in names:
        members, q = groups[name], quota[name]
        picked += [members[round(j * (len(members) - 1) / max(1, q - 1))] for j in range(q)] if q > 1 else members[:q]
    return [scenarios[i] for i in sorted(picked)]


def with_horizon(scenario: Scenario, horizon: int | None) -> Scenario:
    """``scenario`` with its horizon replaced (a run's ``horizon`` setting); unchanged for None."""
    return scenario if horizon is None else scenario.model_copy(update={"horizon": horizon})


class Worlds:
    """Lazily built worlds of a scenario list (a visibility graph costs ~0.5 s on 32×32)."""

    def __init__(self, scenarios: Sequence[Scenario]):
        self.scenarios = list(scenarios)
        self._worlds: dict[int, World] = {}

    def __getitem__(self, index: int) -> World:
        if index not in self._worlds:
            self._worlds[index] = World.for_scenario(self.scenarios[index])
        return self._worlds[index]
