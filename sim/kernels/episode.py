"""Compiled per-step checks of ``sim.episode``: the brute-force separation of every alive pair.

Kept apart from the navigator's kernels on purpose: it is an independent check of the
navigator's guarantee, so it shares no code with what it checks.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def separation(pos: np.ndarray, alive: np.ndarray, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """Smallest distance between two alive agents, and the number of pairs closer than ``limit``.

    Every pair, by brute force (tens of agents per environment: cheaper than any search).

    Returns:
        ``(min_distance, close_pairs)``; +inf where an environment has fewer than two alive.

    Shapes:
        pos: [E, N, 2] float64, alive: [E, N] bool -> [E] float64, [E] int64
    """
    n_env, n = alive.shape
    best = np.full(n_env, np.inf)
    close = np.zeros(n_env, dtype=np.int64)
    for e in range(n_env):
        for i in range(n):
            if not alive[e, i]:
                continue
            xi, yi = pos[e, i, 0], pos[e, i, 1]
            for j in range(i + 1, n):
                if not alive[e, j]:
                    continue
                dx, dy = xi - pos[e, j, 0], yi - pos[e, j, 1]
                d = math.sqrt(dx * dx + dy * dy)
                if d < best[e]:
                    best[e] = d
                if d < limit:
                    close[e] += 1
    return best, close
