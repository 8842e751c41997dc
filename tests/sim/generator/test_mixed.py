"""Family ``mixed``: regions of other families stitched by passages (sim.generator.mixed)."""

import subprocess
import sys
from pathlib import Path

import numpy as np

from sim.blocks import components
from sim.generator import mixed


ROOT = Path(__file__).resolve().parents[3]
# The site kinds each region's family names.
FAMILY_KINDS = ({"room", "door"}, {"bay", "station"}, {"wall", "entrance"}, {"street"})


def test_same_layout_in_a_fresh_process():
    # A different string-hash seed in the child would expose any use of hash() or set order.
    code = ("import numpy as np; from sim.generator import mixed; "
            "l = mixed.layout(np.random.default_rng(8), 48, 36); "
            "print(l.cells.tobytes().hex(), l.sites.tobytes().hex(), l.kinds)")
    # Both children at once: each spends most of its time importing.
    children = [subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, text=True, stdout=subprocess.PIPE,
                                 env={"PYTHONHASHSEED": str(h), "OMP_NUM_THREADS": "1"}) for h in (1, 2)]
    out = [child.communicate(timeout=120)[0] for child in children]
    assert [child.returncode for child in children] == [0, 0]
    layout = mixed.layout(np.random.default_rng(8), 48, 36)
    assert out[0] == out[1] == f"{layout.cells.tobytes().hex()} {layout.sites.tobytes().hex()} {layout.kinds}\n"


def test_regions_draw_different_families():
    for seed in range(8):
        kinds = set(mixed.layout(np.random.default_rng(seed), 48, 48).kinds)
        assert sum(bool(kinds & family) for family in FAMILY_KINDS) >= 2, kinds


def test_streets_are_one_component_with_sites_at_the_edge():
    for seed in range(10):
        layout = mixed.streets(np.random.default_rng(seed), 9, 7)
        assert components(layout.cells).max() == 0
        assert len(layout.sites) and set(layout.kinds) == {"street"}
        a, b = layout.sites.T
        assert np.all((a == 0) | (a == 8) | (b == 0) | (b == 6))
