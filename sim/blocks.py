"""The block network: free unit blocks of a map, their 4-neighbour graph and road cells.

A map of ``width × height`` blocks is rasterised once; a block ``(i, j)`` (its lower-left
corner) is free when its interior meets no obstacle (DESIGN §2). Blocks are numbered in
row-major order (by ``j``, then ``i``), which is the node order of the GRNN (DESIGN §6).

Road maps (DESIGN §5) are unions of 2×2 cells aligned to even coordinates; each free cell is a
horizontal road, a vertical road or a junction.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from functools import cached_property

import numpy as np
import torch

# Neighbour slot order used everywhere (GRNN concatenation, rules): E, N, W, S.
DIRECTIONS = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.int64)
DIRECTION_NAMES = ("E", "N", "W", "S")


class CellType(IntEnum):
    """Type of a 2×2 road-map cell."""

    OBSTACLE = 0
    HORIZONTAL = 1
    VERTICAL = 2
    JUNCTION = 3


def occupancy(width: int, height: int, obstacles: np.ndarray) -> np.ndarray:
    """Rasterise integer-cornered rectangles onto the block grid.

    Args:
        width, height: map size in blocks.
        obstacles: rectangles ``(x0, y0, x1, y1)`` with integer corners inside the map.

    Returns:
        ``occupied[i, j]`` is True when block ``(i, j)`` lies inside some obstacle.

    Shapes:
        obstacles: [R, 4] -> occupied: [width, height] bool
    """
    occupied = np.zeros((width, height), dtype=bool)
    for x0, y0, x1, y1 in np.asarray(obstacles, dtype=np.int64).reshape(-1, 4):
        occupied[x0:x1, y0:y1] = True
    return occupied


def neighbour_free(free: np.ndarray) -> np.ndarray:
    """Whether each grid position's neighbour in each direction is free (False off the grid).

    Shapes:
        free: [W, H] bool -> [4, W, H] bool, slots E, N, W, S (``DIRECTIONS``)
    """
    w, h = free.shape
    padded = np.zeros((w + 2, h + 2), dtype=bool)
    padded[1:-1, 1:-1] = free
    return np.stack([padded[2:, 1:-1], padded[1:-1, 2:], padded[:-2, 1:-1], padded[1:-1, :-2]])


def narrow_blocks(free: np.ndarray) -> np.ndarray:
    """Free blocks that lie in no free 2×2 window (the paper's minimum width of 2).

    Shapes:
        free: [W, H] bool -> [K, 2] int64 block coordinates ``(i, j)``
    """
    w, h = free.shape
    window = np.zeros((w + 1, h + 1), dtype=bool)  # window[a, b]: lower-left corner (a-1, b-1)
    if w >= 2 and h >= 2:
        full = free[:-1, :-1] & free[1:, :-1] & free[:-1, 1:] & free[1:, 1:]
        window[1:w, 1:h] = full
    # A block (i, j) is covered when any of the windows with lower-left in {i-1, i} × {j-1, j} is.
    covered = window[:-1, :-1] | window[1:, :-1] | window[:-1, 1:] | window[1:, 1:]
    bad = free & ~covered
    return np.argwhere(bad).astype(np.int64)


def components(free: np.ndarray) -> np.ndarray:
    """Label the 4-connected components of free blocks.

    Shapes:
        free: [W, H] bool -> labels [W, H] int64, -1 on occupied blocks
    """
    from scipy.ndimage import label

    labels, _ = label(free, structure=[[0, 1, 0], [1, 1, 1], [0, 1, 0]])
    return np.where(free, labels.astype(np.int64) - 1, -1)


@dataclass(frozen=True)
class BlockGrid:
    """Free blocks of one map and their neighbour structure.

    Attributes:
        width, height: map size in blocks.
        free: [W, H] bool, True where the block is free.
        coords: [B, 2] int64, lower-left corner ``(i, j)`` of each free block.
        centres: [B, 2] float64, block centres ``(i + 0.5, j + 0.5)``.
        index: [W, H] int64, block id of each grid position, -1 where occupied.
        neighbours: [B, 4] int64, neighbour block id in slots E, N, W, S, -1 where absent.
    """

    width: int
    height: int
    free: np.ndarray
    coords: np.ndarray
    centres: np.ndarray
    index: np.ndarray
    neighbours: np.ndarray

    @classmethod
    def build(cls, width: int, height: int, obstacles: np.ndarray) -> BlockGrid:
        free = ~occupancy(width, height, obstacles)
        # Row-major by j then i: transpose so argwhere walks rows of constant j.
        coords = np.argwhere(free.T)[:, ::-1].astype(np.int64).copy()
        index = np.full((width, height), -1, dtype=np.int64)
        index[coords[:, 0], coords[:, 1]] = np.arange(len(coords))
        nb = coords[:, None, :] + DIRECTIONS[None, :, :]
        inside = (nb[..., 0] >= 0) & (nb[..., 0] < width) & (nb[..., 1] >= 0) & (nb[..., 1] < height)
        safe = np.where(inside[..., None], nb, 0)
        neighbours = np.where(inside, index[safe[..., 0], safe[..., 1]], -1)
        for array in (free, coords, index, neighbours):
            array.setflags(write=False)
        centres = coords + 0.5
        centres.setflags(write=False)
        return cls(width, height, free, coords, centres, index, neighbours)

    @classmethod
    def from_map(cls, spec) -> BlockGrid:
        """Build from anything with ``width``, ``height`` and ``obstacle_array()`` (a Map)."""
        return cls.build(spec.width, spec.height, spec.obstacle_array())

    @property
    def count(self) -> int:
        return len(self.coords)

    @cached_property
    def _index_tensor(self) -> torch.Tensor:
        return torch.from_numpy(self.index.copy())  # [W, H]; the numpy array is read-only

    def locate(self, positions):
        """The rule's input position: ``x -> (block of I(x), x − I(x))``, ``I(x) = floor(x) + 0.5``.

        The one place that maps positions to blocks (DESIGN §2, §6): the learned rule, the
        expert, the episode's arrival test, demonstrations and the service all call it.

        Args:
            positions: a tensor, or anything numpy reads (then numpy arrays come back).

        Returns:
            ``(block, offset)``: the block id (-1 outside the map or on an occupied block) and
            the offset from that block's centre (also where the block is -1).

        Shapes:
            positions: [..., 2] -> block [...] int64, offset [..., 2] (the positions' dtype)
        """
        if not torch.is_tensor(positions):
            block, offset = self.locate(torch.as_tensor(np.asarray(positions, dtype=np.float64)))
            return block.numpy(), offset.numpy()
        floor = torch.floor(positions)
        cell = floor.long()
        i = cell[..., 0].clamp(0, self.width - 1)
        j = cell[..., 1].clamp(0, self.height - 1)
        inside = (cell[..., 0] == i) & (cell[..., 1] == j)
        block = torch.where(inside, self._index_tensor[i, j], -1)
        return block, positions - (floor + 0.5)

    def cell_types(self) -> np.ndarray | None:
        """Road-map cell types, or None if this is not a road map.

        Returns:
            ``types[a, b]`` is the :class:`CellType` of the cell with lower-left ``(2a, 2b)``.

        Shapes:
            -> [W/2, H/2] int64
        """
        if self.width % 2 or self.height % 2:
            return None
        w, h = self.width // 2, self.height // 2
        quads = self.free.reshape(w, 2, h, 2).transpose(0, 2, 1, 3).reshape(w, h, 4)
        if np.any(quads.any(-1) != quads.all(-1)):
            return None  # some cell is partly free
        cell_free = quads.all(-1)
        east, north, west, south = neighbour_free(cell_free)
        types = np.full((w, h), CellType.JUNCTION, dtype=np.int64)
        types[east & west & ~north & ~south] = CellType.HORIZONTAL
        types[north & south & ~east & ~west] = CellType.VERTICAL
        types[~cell_free] = CellType.OBSTACLE
        return types
