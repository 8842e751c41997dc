"""The viewer's scene as plain arrays: obstacle boxes, grid lines, rule arrows and group colours.

Pure functions of a map (and, for the arrows, of a policy), so they are tested without a browser;
:mod:`server.viewer` hands their arrays to viser once per scenario.
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh

from sim.world import World

# Tableau 10: group k is drawn in colour k mod 10.
PALETTE = np.array([[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
                    [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207]], dtype=np.uint8)


def obstacle_mesh(rects: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """All obstacles as one triangle mesh of boxes standing on z = 0.

    Shapes:
        rects: [K, 4] (x0, y0, x1, y1) -> vertices [8K, 3] float32, faces [12K, 3] uint32
    """
    boxes = []
    for x0, y0, x1, y1 in np.asarray(rects, dtype=np.float64).reshape(-1, 4):
        box = trimesh.creation.box(extents=[x1 - x0, y1 - y0, height])
        box.apply_translation([(x0 + x1) / 2, (y0 + y1) / 2, height / 2])
        boxes.append(box)
    mesh = trimesh.util.concatenate(boxes)
    return np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.uint32)


def grid_segments(width: int, height: int, z: float = 0.0) -> np.ndarray:
    """The block grid: one segment per grid line, boundary included.

    Shapes:
        -> [(width + 1) + (height + 1), 2, 3] float32
    """
    xs = np.arange(width + 1, dtype=np.float32)
    ys = np.arange(height + 1, dtype=np.float32)
    vertical = np.stack([np.stack([xs, np.zeros_like(xs)], -1), np.stack([xs, np.full_like(xs, height)], -1)], 1)
    horizontal = np.stack([np.stack([np.zeros_like(ys), ys], -1), np.stack([np.full_like(ys, width), ys], -1)], 1)
    seg = np.concatenate([vertical, horizontal])
    return np.concatenate([seg, np.full(seg.shape[:2] + (1,), z, dtype=np.float32)], -1)


def rule_arrows(policy, world: World, goal_id: int, length: float = 0.8, z: float = 0.03) -> np.ndarray:
    """Arrows per free block: the policy's velocity at the block centre toward one goal.

    An arrow of ``length`` blocks is a velocity of ``v_max``; blocks where the policy answers
    (near) zero, e.g. the goal's own block, get none.

    Shapes:
        -> [A, 2, 3] float32 (start, end), A ≤ free blocks
    """
    centres = torch.tensor(world.grid.centres, dtype=torch.float64)
    with torch.inference_mode():
        v = policy(centres, torch.full((len(centres),), int(goal_id), dtype=torch.long))
    v = (v.numpy() / world.v_max) * length
    keep = np.linalg.norm(v, axis=-1) > 1e-3 * length
    c, v = centres.numpy()[keep], v[keep]
    ends = np.stack([c - v / 2, c + v / 2], 1)
    return np.concatenate([ends, np.full(ends.shape[:2] + (1,), z)], -1).astype(np.float32)
