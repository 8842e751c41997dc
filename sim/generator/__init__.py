"""Seeded scenario generators: families of maps like the sites users upload (DESIGN §9).

Today one family: ``roads_v1`` (:mod:`sim.generator.roads_v1`), the road-map generator that made
the v1 sets. Families of v2 draw a :class:`~sim.generator.layout.Layout` (free 2×2 cells and the
sites where their users put starts and goals) that the common code turns into a scenario.
"""

from sim.generator.layout import Layout
from sim.generator.roads_v1 import GeneratorConfig, cell_grid, check_scenario, generate_scenario, generate_set

__all__ = ["GeneratorConfig", "Layout", "cell_grid", "check_scenario", "generate_scenario", "generate_set"]
