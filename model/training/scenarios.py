"""The scenario sets a training run works on: a horizon override and lazily built worlds."""

from __future__ import annotations

from collections.abc import Sequence

from sim.maps import Scenario
from sim.world import World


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
