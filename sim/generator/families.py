"""The registry of v2 families: family id -> ``layout(rng, width, height) -> Layout | None``.

A family is a module of this package named by its id, exposing ``layout`` (the contract is in
:mod:`sim.generator.layout`). Adding one is one line in ``NAMES``; ``roads_v1`` is not here, as
it predates the contract and keeps its own generator (:mod:`sim.generator.roads_v1`).
"""

from __future__ import annotations

import importlib
from types import MappingProxyType

from sim.generator.compose import Family

NAMES = (
    "roads",
    "rings",
    "corridors",
    "rooms",
    "aisles",
    "halls",
    "mixed",
)

# Imported by name so that a new family is one line above; the modules import nothing from here.
FAMILIES: MappingProxyType[str, Family] = MappingProxyType(
    {name: importlib.import_module(f"sim.generator.{name}").layout for name in NAMES})
