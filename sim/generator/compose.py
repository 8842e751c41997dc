"""A family's layout made into a scenario: obstacles, groups, crowd and horizon, validated (DESIGN §3, §9).

:func:`generate_scenario` draws the size and the density, then asks the family for layouts
until one gives a scenario: its free cells must be one component, its sites must hold the
groups, and every group must be able to have eligible agents (:mod:`sim.generator.horizon`);
anything else is redrawn, and after ``max_attempts`` the generator gives up with the last
reason. The result is checked by :func:`sim.maps.parse_scenario` before it is returned.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim.generator.grid import connected, merge_rectangles
from sim.generator.groups import group_range, min_route, place_groups
from sim.generator.horizon import Ineligible, horizon_for, shortest_distances
from sim.generator.layout import Layout
from sim.maps import parse_scenario

Family = Callable[[np.random.Generator, int, int], Layout | None]


@dataclass(frozen=True, kw_only=True)
class ScenarioConfig:
    """Knobs of a v2 scenario that the set manifest does not vary.

    Args:
        min_groups, max_groups: bounds of the group count (scaled with the map: ``group_range``).
        min_route: least block route of a group on small maps (scaled: ``groups.min_route``).
        pair_prob: chance that a later flow comes as an opposing pair.
        min_horizon, max_horizon, slack, horizon_step: the horizon rule (``horizon_for``).
        radius, v_max: agent parameters written into every scenario (DESIGN §2).
        max_attempts: layouts drawn (at the drawn size) before giving up.
    """

    min_groups: int = 2
    max_groups: int = 12
    min_route: int = 10
    pair_prob: float = 0.6
    min_horizon: int = 500
    max_horizon: int = 2000
    slack: int = 100
    horizon_step: int = 50
    radius: float = 0.3
    v_max: float = 0.2
    max_attempts: int = 100

    def __post_init__(self) -> None:
        if not 2 <= self.min_groups <= self.max_groups:
            raise ValueError(f"ScenarioConfig: need 2 <= min_groups <= max_groups, got "
                             f"{self.min_groups}, {self.max_groups}")
        if not 0 < self.min_horizon <= self.max_horizon:
            raise ValueError("ScenarioConfig: need 0 < min_horizon <= max_horizon")


def generate_scenario(rng: np.random.Generator, family: str, draw: Family, name: str, *,
                      sizes: tuple[int, int], densities: tuple[float, float], agents: tuple[int, int],
                      config: ScenarioConfig = ScenarioConfig()) -> dict:
    """One scenario of a v2 family.

    Args:
        rng: the only source of randomness.
        family: the family's id, written as ``"family"``.
        draw: the family's ``layout(rng, width, height)``.
        name: scenario name.
        sizes: range of the width and the height (even, each drawn independently).
        densities: range of the crowd density, agents per free block.
        agents: bounds the crowd is clipped to.
        config: the rest.
    Returns:
        scenario dict (DESIGN §3 plus ``"family"``), ready for ``json.dumps``.
    Raises:
        RuntimeError: when no layout in ``max_attempts`` gives a scenario, with the last reason.
    """
    lo, hi = sizes
    # The size is drawn once, so that sizes whose layouts fail more often stay as likely.
    width, height = (2 * int(rng.integers(lo // 2, hi // 2 + 1)) for _ in range(2))
    density = float(rng.uniform(*densities))
    least, most = group_range(width, height, config.min_groups, config.max_groups)
    route = min_route(width, height, config.min_route)
    # The longest SD the cap allows, in cells (a cell route of k hops spans about 2k blocks).
    most_cells = (config.max_horizon - config.slack) * config.v_max / 4
    reason = "every layout was None"
    for _ in range(config.max_attempts):
        layout = draw(rng, width, height)
        if layout is None:
            continue
        if layout.cells.shape != (width // 2, height // 2):
            raise ValueError(f"family {family!r} drew cells of shape {layout.cells.shape} "
                             f"for a {width}x{height} map; expected {(width // 2, height // 2)}")
        if not connected(layout.cells):
            reason = "free cells not one component"
            continue
        groups = place_groups(rng, layout, int(rng.integers(least, most + 1)), route, most_cells, config.pair_prob)
        if groups is None:
            reason = "sites cannot hold the groups"
            continue
        obstacles = merge_rectangles(~layout.cells.T)
        crowd = int(np.clip(round(density * 4 * int(layout.cells.sum())), *agents))
        sd = shortest_distances(width, height, obstacles, groups, config.radius)
        try:
            horizon = horizon_for(sd, crowd, config.radius, config.v_max, least=config.min_horizon,
                                  cap=config.max_horizon, slack=config.slack, step=config.horizon_step)
        except Ineligible as err:
            reason = str(err)
            continue
        data = {
            "version": 1, "name": name, "family": family, "width": width, "height": height,
            "obstacles": obstacles, "groups": groups, "max_agents": crowd, "horizon": horizon,
            "agent": {"radius": float(config.radius), "v_max": float(config.v_max)},
        }
        parse_scenario(data)
        return data
    raise RuntimeError(f"family {family!r}: no valid {width}x{height} scenario in {config.max_attempts} "
                       f"attempts (last: {reason})")
