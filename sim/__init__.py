"""The simulation: map → blocks → shortest paths → crowd step, and the episode loop around it.

The public nouns, one import away (``from sim import World, rollout``):

- ``Map``, ``Scenario``, ``load``, ``parse``, ... (``sim.maps``): validated map files;
- ``BlockGrid``, ``CellType`` (``sim.blocks``): free blocks, their neighbours, ``I(x)``, road cells;
- ``VisibilityGraph`` (``sim.paths``): ``SD`` / ``SP`` among the inflated obstacles;
- ``Simulator``, ``CrowdState``, ``NavigatorConfig`` (``sim.crowd``): the collision-free step;
- ``World``, ``clamp_speed`` (``sim.world``): a map made ready for agents;
- ``Episode``, ``rollout``, ``EpisodeConfig``, ``EpisodeResult`` (``sim.episode``): the one stepper;
- ``BaselinePolicy``, ``ExpertPolicy`` (``sim.rules``): the policies that need no learning;
- ``EpisodeMetrics`` (``sim.metrics``).

Tools that only some callers want stay in their modules: ``sim.generator`` (scenario sets),
``sim.evaluate`` (tables of runs), ``sim.warmup`` (loads the compiled kernels), ``sim.files``.
Modules inside ``sim`` import from the concrete submodules, never from this facade.
"""

from sim.blocks import BlockGrid, CellType
from sim.crowd import CrowdState, NavigatorConfig, Simulator
from sim.episode import Episode, EpisodeConfig, EpisodeResult, make_simulator, rollout
from sim.maps import Map, MapError, MapLimits, Scenario, dumps, load, parse, parse_map, parse_scenario, save
from sim.metrics import EpisodeMetrics
from sim.paths import VisibilityGraph
from sim.rules import BaselinePolicy, ExpertPolicy, NotARoadMapError
from sim.world import World, clamp_speed

__all__ = [
    "BaselinePolicy", "BlockGrid", "CellType", "CrowdState", "Episode", "EpisodeConfig", "EpisodeMetrics",
    "EpisodeResult", "ExpertPolicy", "Map", "MapError", "MapLimits", "NavigatorConfig", "NotARoadMapError",
    "Scenario", "Simulator", "VisibilityGraph", "World", "clamp_speed", "dumps", "load", "make_simulator",
    "parse", "parse_map", "parse_scenario", "rollout", "save",
]
