"""Ragged arrays of the shortest-path build: per-row item lists as flat data plus offsets.

The trace, the block tables and the box index all keep lists of varying length this way, and
all of them flatten a batch of ranges with the one ``expand_ranges``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridCsr:
    """Items listed per grid position ``i * height + j``: ``data[start[g]:start[g] + count[g]]``.

    The positions are the flat layout of a ``[width, height]`` array (``BlockGrid.index``'s),
    every grid position, free or not.
    """

    start: np.ndarray
    count: np.ndarray
    data: np.ndarray  # [N, k] float64 boxes (k = 4 or 8) or points (k = 2)
    ids: np.ndarray  # [N] int64 caller's id of each item (for cells: the group it belongs to)

    @classmethod
    def build(cls, n_blocks: int, block: np.ndarray, data: np.ndarray, ids: np.ndarray) -> "GridCsr":
        order = np.argsort(block, kind="stable")
        count = np.bincount(block, minlength=n_blocks)
        return cls(np.cumsum(count) - count, count, data[order], ids[order])


def expand_ranges(start: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flatten ragged ranges: the pairs ``(i, start[i] + k)`` for ``k < count[i]``, in order.

    Callers that only need the flat indices ``concat(arange(s, s + c))`` take the second array.

    Args:
        start: first index of each range.
        count: length of each range (non-negative).

    Returns:
        ``(owner, index)``: the range each flat entry comes from, and the entry itself.

    Shapes:
        start [n], count [n] -> [S], [S] with ``S = count.sum()``
    """
    owner = np.repeat(np.arange(len(start)), count)
    offset = np.cumsum(count) - count
    return owner, np.repeat(start - offset, count) + np.arange(len(owner))


def unique(a: np.ndarray) -> np.ndarray:
    """Sorted distinct values, by one sort. Shapes: [n] -> [m].

    ``np.unique`` is slower by two orders of magnitude on this numpy for integer keys.
    """
    srt = np.sort(a)
    return srt[np.append(True, srt[1:] != srt[:-1])] if len(srt) else srt
