"""What a map family draws: free cells and the sites where its users put starts and goals.

Every family of v2 draws on the grid of 2×2-block *cells* aligned to even coordinates (DESIGN
§5, §9): a map of ``width × height`` blocks has ``width/2 × height/2`` cells, each wholly free
or wholly filled. So every generated map is a road map, the expert of DESIGN §5 applies to it
(the IL teacher and a reference row), and every free block lies in a free 2×2 window (the
paper's minimum width). A family is a function ``layout(rng, width, height) -> Layout | None``
(None: nothing fits at this size, draw again); the common code turns the layout into obstacles,
groups, a crowd size and a horizon.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Layout:
    """A family's drawing of one map.

    Attributes:
        cells: ``cells[a, b]`` is True where the cell with lower-left block ``(2a, 2b)`` is free.
        sites: free cells where a group may start or end (by a wall, in a bay, at a door, at a
            station), as cell coordinates ``(a, b)``; the common code picks among them.
        kinds: one label per site (``"wall"``, ``"bay"``, ``"door"``, ``"station"``, ...), so
            group placement can pair, e.g., a bay with a station.

    Shapes:
        cells: [width/2, height/2] bool; sites: [S, 2] int64; kinds: tuple of S str
    """

    cells: np.ndarray
    sites: np.ndarray
    kinds: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.cells.ndim != 2 or self.cells.dtype != bool:
            raise ValueError(f"Layout.cells must be a 2-D bool array, got {self.cells.dtype} {self.cells.shape}")
        if self.sites.ndim != 2 or self.sites.shape[1] != 2 or len(self.kinds) != len(self.sites):
            raise ValueError(f"Layout.sites must be [S, 2] with one kind each, got {self.sites.shape} "
                             f"and {len(self.kinds)} kinds")
        if len(self.sites) and not self.cells[self.sites[:, 0], self.sites[:, 1]].all():
            raise ValueError("Layout.sites must be free cells")
