"""Seeded scenario generators: families of maps like the sites users upload (DESIGN §9).

A v2 *family* is a module of this package named by its id that draws a
:class:`~sim.generator.layout.Layout` (free 2×2 cells and the sites where its users put starts
and goals): ``roads`` (street grids), ``rings`` (ring roads), ``corridors`` (corridor networks
of a building); the registry is :data:`FAMILIES` (:mod:`sim.generator.families`). The common
code (:mod:`~sim.generator.compose`) turns a layout into a scenario: merged obstacles, groups
on sites (:mod:`~sim.generator.groups`, :mod:`~sim.generator.flows`), a crowd scaled with the
free area and a horizon that follows from the routes (:mod:`~sim.generator.horizon`). Sets and
the manifest of every shipped set live in :mod:`~sim.generator.sets`.

``roads_v1`` (:mod:`sim.generator.roads_v1`, :mod:`~sim.generator.groups_v1`) is the road-map
generator that made the v1 sets; it is kept as it was, so those sets regenerate exactly.
"""

from sim.generator.compose import ScenarioConfig
from sim.generator.families import FAMILIES
from sim.generator.horizon import Ineligible, horizon_for, shortest_distances
from sim.generator.layout import Layout
from sim.generator.roads_v1 import GeneratorConfig, cell_grid, check_scenario, generate_scenario, generate_set
from sim.generator.sets import (V1, Manifest, Part, SetClash, SetSpec, build_set, build_sets, generate, load_manifest,
                                map_key, write_set)

__all__ = ["FAMILIES", "GeneratorConfig", "Ineligible", "Layout", "Manifest", "Part", "ScenarioConfig", "SetClash",
           "SetSpec", "V1", "build_set", "build_sets", "cell_grid", "check_scenario", "generate", "generate_scenario",
           "generate_set", "horizon_for", "load_manifest", "map_key", "shortest_distances",
           "write_set"]
