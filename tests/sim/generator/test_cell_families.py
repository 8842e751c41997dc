"""What every cell family of its own module must satisfy, over many sizes and seeds (rooms, aisles,
halls, mixed); each family's own features are tested in its ``test_<family>.py``."""

import numpy as np
import pytest

from sim.generator import aisles, halls, mixed, rooms
from tests.sim.generator._family_checks import SIZES, check_deterministic, check_layout

SEEDS = range(5)
# Family -> the seed of its determinism check (each file had its own).
FAMILIES = {"rooms": (rooms, 3), "aisles": (aisles, 4), "halls": (halls, 5), "mixed": (mixed, 6)}


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize(("width", "height"), SIZES)
def test_layouts_are_usable_road_maps(family, width, height):
    module, _ = FAMILIES[family]
    for seed in SEEDS:
        check_layout(module.layout(np.random.default_rng(seed), width, height), width, height)


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize(("width", "height"), [(12, 12), (40, 28)])
def test_same_seed_same_layout(family, width, height):
    module, seed = FAMILIES[family]
    check_deterministic(module.layout, seed, width, height)
