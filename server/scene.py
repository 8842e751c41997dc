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


def policy_period(policy) -> int | None:
    """A timed policy's cycle in steps (its net's, or what a service said); None for a static one."""
    if not getattr(policy, "timed", False):
        return None
    net = getattr(policy, "net", None)
    return net.config.period if net is not None else getattr(policy, "period", None)


def rule_arrows(policy, world: World, goal_id: int, length: float = 0.8, z: float = 0.03,
                step: int = 0) -> np.ndarray:
    """Arrows per free block: the policy's velocity at the block centre toward one goal (at ``step``).

    An arrow of ``length`` blocks is a velocity of ``v_max``; blocks where the policy answers
    (near) zero, e.g. the goal's own block, get none. A ``timed`` policy is asked at ``step``.

    Shapes:
        -> [A, 2, 3] float32 (start, end), A ≤ free blocks
    """
    centres = torch.tensor(world.grid.centres, dtype=torch.float64)
    goals = torch.full((len(centres),), int(goal_id), dtype=torch.long)
    with torch.inference_mode():
        v = policy(centres, goals, step=step) if getattr(policy, "timed", False) else policy(centres, goals)
    v = (v.numpy() / world.v_max) * length
    keep = np.linalg.norm(v, axis=-1) > 1e-3 * length
    c, v = centres.numpy()[keep], v[keep]
    ends = np.stack([c - v / 2, c + v / 2], 1)
    return np.concatenate([ends, np.full(ends.shape[:2] + (1,), z)], -1).astype(np.float32)


class ArrowCache:
    """Rule arrows of one policy and goal, per phase: a timed rule's field repeats every period,
    so a playing viewer computes each phase once (a static rule has one entry).

    Args:
        size: the most phases kept (a long period is recomputed past it rather than held).
    """

    def __init__(self, size: int = 1024):
        self.size = size
        self._of: tuple = (None, None, None)  # the policy, world and goal the points are of
        self._points: dict[int | None, np.ndarray] = {}

    def get(self, policy, world: World, goal_id: int, step: int) -> np.ndarray:
        """:func:`rule_arrows` at ``step``. Shapes: -> [A, 2, 3] float32."""
        old_policy, old_world, old_goal = self._of
        if not (policy is old_policy and world is old_world and int(goal_id) == old_goal):
            self._of, self._points = (policy, world, int(goal_id)), {}
        period = policy_period(policy)
        phase = None if period is None else int(step) % period
        if phase not in self._points:
            if len(self._points) >= self.size:
                self._points.clear()
            self._points[phase] = rule_arrows(policy, world, goal_id, step=int(step))
        return self._points[phase]


def fit_camera(width: float, height: float, aspect: float = 1.6, free: float = 0.7,
               fov: float = np.deg2rad(40.0), margin: float = 1.08) -> tuple[np.ndarray, np.ndarray, float]:
    """A top-down camera (y up on screen) that frames a ``width`` × ``height`` map.

    The map is fitted into the left ``free`` part of a window of ``aspect`` (width / height),
    the rest being covered by the GUI panel; narrower windows see the whole map, less centred.

    Returns:
        ``(position [3], look_at [3], fov)``, fov vertical in radians.
    """
    view_h = margin * max(height, width / (aspect * free))  # visible height needed at the map's plane
    dist = view_h / (2 * np.tan(fov / 2))
    # Shift the view so the map's centre sits in the middle of the part the panel leaves free.
    look_at = np.array([width / 2 + (1 - free) / 2 * aspect * view_h, height / 2, 0.0])
    # A hair south of straight above: orbit controls cannot look exactly along their up axis.
    return look_at + np.array([0.0, -1e-3 * dist, dist]), look_at, float(fov)


FLOOR_COLOUR = (245, 245, 240)
# ColorBrewer YlOrRd: light yellow for little time spent, dark red for the most.
HEAT_STOPS = np.array([[255, 237, 160], [253, 141, 60], [189, 0, 38]], dtype=np.float64)


def heat_levels(heat: np.ndarray) -> np.ndarray:
    """Level per block of the congestion heatmap: ``√(h / max)``, 0 where no agent was (those
    blocks are not drawn). The square root, as in the editor, keeps the blocks agents only pass
    through visible beside the few where they queue.

    Shapes: heat [B] (agent-steps per block) -> [B] float32 in [0, 1]
    """
    heat = np.asarray(heat, dtype=np.float64)
    most = heat.max(initial=0.0)
    return (np.sqrt(heat / most) if most > 0 else np.zeros_like(heat)).astype(np.float32)


def heat_colours(levels: np.ndarray) -> np.ndarray:
    """Colours of heatmap levels along :data:`HEAT_STOPS`. Shapes: levels [B] in [0, 1] -> [B, 3] uint8."""
    x = np.linspace(0.0, 1.0, len(HEAT_STOPS))
    rgb = np.stack([np.interp(levels, x, HEAT_STOPS[:, c]) for c in range(3)], -1)
    return np.round(rgb).astype(np.uint8)


def hex_colour(rgb) -> str:
    return "#" + "".join(f"{int(c):02x}" for c in rgb)


def legend_html(groups, arrow_group: int | None, heatmap: bool = False) -> str:
    """The viewer's legend: each group (numbered from 1, as the editor numbers them) in its
    colour with its start and goal, what the shapes are, and what the arrows show.

    Args:
        groups: the scenario's groups (``start``, ``goal``, ``count`` or None).
        arrow_group: index of the group whose goal the rule arrows point to; None: no arrows.
        heatmap: the heatmap is shown.
    """
    def swatch(rgb, shape="●"):
        return f'<span style="color:{hex_colour(rgb)};font-size:1.1em">{shape}</span>'

    rows = []
    for k, g in enumerate(groups):
        colour = PALETTE[k % len(PALETTE)]
        count = "" if g.count is None else f", {g.count} agents"
        rows.append(f"<li>{swatch(colour)} <b>group {k + 1}</b>: start ({g.start[0]:g}, {g.start[1]:g}) "
                    f"→ goal ({g.goal[0]:g}, {g.goal[1]:g}){count}</li>")
    keys = ["■ start (small square), ◆ goal (large diamond), ● agent: in its group's colour",
            "grey boxes: obstacles; thin lines: the block grid"]
    if arrow_group is not None:
        dark = (PALETTE[arrow_group % len(PALETTE)] * 0.6).astype(np.uint8)
        keys.append(f"{swatch(dark, '➜')} rule arrows: the policy's velocity at each block centre toward the goal "
                    f"of group {arrow_group + 1} (full length = v_max)")
    if heatmap:
        keys.append(f"{swatch(HEAT_STOPS[0], '■')}{swatch(HEAT_STOPS[1], '■')}{swatch(HEAT_STOPS[2], '■')} "
                    "heatmap: agent-steps spent per block this episode, yellow to dark red = few to most "
                    "(relative to the busiest block)")
    items = "".join(rows) + "".join(f"<li>{k}</li>" for k in keys)
    return f'<div style="font-size:0.85em"><b>Legend</b><ul style="margin:0.2em 0;padding-left:1.2em">{items}</ul></div>'
