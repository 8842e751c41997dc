"""RVO2's classic examples, Circle and Blocks, as scenario files (a script, not a test).

Run: ``.venv/bin/python bench/rvo_examples.py`` writes ``scenarios/examples/rvo-circle.json``
and ``scenarios/examples/rvo-blocks.json``; the files are canonical (``sim.maps.dumps``), so a
rerun reproduces them byte for byte. ``tests/sim/test_rvo_examples.py`` runs both with the
baseline policy, and ``bench/bench_sim.py`` runs both with our navigator and with ORCA.

The ports, in our units (blocks; r = 0.3, v_max = 0.2 per step):

- Circle (RVO2 ``examples/Circle``: 250 agents on a circle of radius 200, each heading for the
  antipodal point). Here ``n`` agents on a circle of radius ``ring`` around the centre of an
  open square map, one group per agent with ``count: 1``, so everyone is born at step 0 and
  the whole crowd meets in the middle at once.
- Blocks (RVO2 ``examples/Blocks``: a 5×5 grid of agents in each of the four corners, each
  heading for its point reflection through the centre, four square obstacles in the middle).
  Here a ``side``×``side`` grid per corner, one group per agent, goals reflected through the
  centre, and four 6×6 squares with 4-block streets between them.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim import Scenario, parse_scenario, save  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "scenarios" / "examples"


def circle(n: int = 32, size: int = 20, ring: float = 9.0, horizon: int = 250) -> dict[str, Any]:
    """``n`` agents on a circle, each going to the antipodal point.

    Neighbouring starts are ``2π·ring/n`` apart (1.77 blocks by default, ample for ``2r`` plus
    the spawn jitter), and the ring keeps ``size/2 − ring`` from the walls.
    """
    c = size / 2
    groups = []
    for k in range(n):
        a = 2 * math.pi * k / n
        # Rounded so the file reads well; antipodes stay exact reflections through the centre.
        x, y = round(ring * math.cos(a), 3), round(ring * math.sin(a), 3)
        groups.append({"start": [round(c + x, 3), round(c + y, 3)], "goal": [round(c - x, 3), round(c - y, 3)],
                       "count": 1})
    return {"version": 1, "name": "rvo-circle", "width": size, "height": size, "obstacles": [],
            "groups": groups, "max_agents": n, "horizon": horizon, "agent": {"radius": 0.3, "v_max": 0.2}}


def blocks(side: int = 4, size: int = 32, horizon: int = 500) -> dict[str, Any]:
    """Four corner grids of ``side``×``side`` agents, goals reflected through the centre.

    Obstacles are RVO2's four squares scaled by 1/5 (RVO2: ±10…±40 around the centre; here
    ±2…±8, integer corners), which leaves 4-block streets between them and 8-block roads
    along the walls.
    """
    c = size // 2
    near, far = 2, 8
    obstacles = [[c + x0, c + y0, c + x1, c + y1]
                 for x0, x1 in ((-far, -near), (near, far)) for y0, y1 in ((-far, -near), (near, far))]
    groups = []
    for sx in (1, -1):
        for sy in (1, -1):
            for i in range(side):
                for j in range(side):
                    # Corner grid with spacing 1, its nearest agent 1.5 blocks from both walls.
                    x = 1.5 + i if sx > 0 else size - 1.5 - i
                    y = 1.5 + j if sy > 0 else size - 1.5 - j
                    groups.append({"start": [x, y], "goal": [size - x, size - y], "count": 1})
    return {"version": 1, "name": "rvo-blocks", "width": size, "height": size, "obstacles": obstacles,
            "groups": groups, "max_agents": len(groups), "horizon": horizon,
            "agent": {"radius": 0.3, "v_max": 0.2}}


def examples() -> list[Scenario]:
    """Both examples, validated."""
    return [parse_scenario(circle()), parse_scenario(blocks())]


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for spec in examples():
        path = OUT / f"{spec.name}.json"
        save(spec, path)
        print(f"wrote {path.relative_to(OUT.parents[1])}: {len(spec.groups)} agents, "
              f"{spec.width}x{spec.height}, {len(spec.obstacles)} obstacles, horizon {spec.horizon}")


if __name__ == "__main__":
    main()
