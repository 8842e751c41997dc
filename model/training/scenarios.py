"""The scenario sets a training run works on: a horizon override and lazily built worlds."""

from __future__ import annotations

from collections.abc import Sequence

from sim.maps import Scenario
from sim.world import World


def spread(items: Sequence, count: int) -> list:
    """``count`` items taken evenly over the sequence, first and last included (all if fewer).

    Validation folders are sorted by name, and v2 names interleave families within size tiers
    (``validation-000-aisles``, ``validation-000-corridors``, ...), so the first ``count`` would
    all be small maps: an even spread sees every tier and family.
    """
    items = list(items)
    if count >= len(items):
        return items
    return [items[round(i * (len(items) - 1) / max(1, count - 1))] for i in range(count)]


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
