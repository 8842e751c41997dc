"""The viewer's views of an episode over time: a congestion heatmap, a plot of delivered / stuck, a legend.

:class:`Overlays` belongs to one :class:`server.viewer.Viewer`. It accumulates, as the episode
steps, the agent-steps spent in each block (what the editor's heatmap shows for a finished run)
and the stepper's own counts (:meth:`sim.episode.Episode.counts`), and draws them at the
viewer's readout rate: the heatmap as one batched mesh of block squares whose colours change,
the counts as a uPlot chart in the panel.
"""

from __future__ import annotations

import numpy as np
import torch
import viser

from server.scene import PALETTE, heat_colours, heat_levels, hex_colour, legend_html
from sim.episode import Episode
from sim.metrics import soft_min
from sim.world import World

HEAT_Z = 0.005  # above the floor, under the grid lines, arrows and agents


class Overlays:
    """Heatmap toggle, delivered / stuck plot and legend of a viewer's panel.

    Attributes:
        heat: [B] agent-steps spent in each free block of the world since the episode began.
        steps, delivered, stuck: the plot's series, one entry per step taken (step 0 included).
    """

    def __init__(self, server: viser.ViserServer):
        self.server = server
        gui = server.gui
        self.gui_heatmap = gui.add_checkbox("Heatmap", False, hint="time agents spent per block this episode")
        self.gui_plot = gui.add_uplot(
            (np.zeros(1), np.zeros(1), np.zeros(1)),
            ({"label": "step"}, {"label": "delivered", "stroke": hex_colour(PALETTE[2]), "width": 2},
             {"label": "stuck", "stroke": hex_colour(PALETTE[3]), "width": 2}),
            title="delivered / stuck over time", aspect=1.6, scales={"x": {"time": False}})
        self.gui_legend = gui.add_html("")
        self._node: viser.BatchedMeshHandle | None = None
        self.world: World | None = None
        self._legend_args: tuple = ((), None)

    def rebuild(self, world: World) -> None:
        """A new scenario: the heatmap's blocks are the new world's free blocks."""
        self._remove()
        self.world = world
        self.heat = np.zeros(world.grid.count, dtype=np.float64)

    def reset(self, episode: Episode) -> None:
        """A fresh episode: nothing accumulated yet but its step 0."""
        self.heat[:] = 0.0
        self.steps, self.delivered, self.stuck = [], [], []
        self.record(episode)

    def record(self, episode: Episode) -> None:
        """Add the episode's state after a step: its agents to the heat of their blocks, its counts to the plot."""
        block = self.world.grid.locate(episode.positions[0])[0].numpy()
        block = block[episode.alive[0].numpy() & (block >= 0)]
        np.add.at(self.heat, block, 1.0)
        delivered, stuck = episode.counts()
        self.steps.append(episode.t)
        self.delivered.append(int(delivered[0]))
        self.stuck.append(int(stuck[0]))

    def draw(self) -> None:
        """Send the plot's series and, while the toggle is on, the heatmap's colours."""
        self.gui_plot.data = tuple(np.asarray(s, dtype=np.float64) for s in (self.steps, self.delivered, self.stuck))
        if not self.gui_heatmap.value:
            self._remove()
            return
        levels = heat_levels(self.heat)
        if self._node is None:
            self._node = self._add_node()
        self._node.batched_scales = (levels > 0).astype(np.float32)  # blocks no agent was in are not drawn
        self._node.batched_colors = heat_colours(levels)
        self._levels = levels

    def legend(self, *args) -> None:
        """Redraw the legend: ``(groups, arrow group or None)`` as :func:`server.scene.legend_html`
        takes them; without arguments, the last ones again (after the heatmap toggled)."""
        self._legend_args = args or self._legend_args
        self.gui_legend.content = legend_html(*self._legend_args, heatmap=bool(self.gui_heatmap.value))

    def _add_node(self) -> viser.BatchedMeshHandle:
        square = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]], dtype=np.float32)
        faces = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
        centres = self.world.grid.centres
        n = len(centres)
        positions = np.concatenate([centres, np.full((n, 1), HEAT_Z)], 1).astype(np.float32)
        return self.server.scene.add_batched_meshes_simple(
            "/map/heatmap", square, faces, batched_wxyzs=np.tile([1.0, 0, 0, 0], (n, 1)),
            batched_positions=positions, batched_scales=np.zeros(n, dtype=np.float32),
            batched_colors=heat_colours(np.zeros(n)),
            lod="off", material="toon3", cast_shadow=False, receive_shadow=False)

    def _remove(self) -> None:
        if self._node is not None:
            self._node.remove()
            self._node = None

    @property
    def shown(self) -> np.ndarray | None:
        """Heat level per block (:func:`server.scene.heat_levels`) as drawn now (None: not shown). Shapes: -> [B]."""
        return None if self._node is None else self._levels



def readout(episode: Episode, policy: str, period: int | None = None) -> str:
    """Markdown table: step, alive, delivered, stuck, collisions, R_0 and R_∞ of the episode so far;
    the phase of a timed rule (``period`` in steps) too."""
    e = episode
    result = e.result()
    m = result.metrics[0]
    born = result.born_f[0]

    def r(f: np.ndarray, alpha: float) -> str:
        return f"{float(soft_min(torch.from_numpy(f), alpha)):.3f}" if len(f) else "–"

    rows = [("step", f"{e.t} / {e.scenario.horizon}"), ("policy", policy),
            *([("phase", f"{e.t % period} / {period}")] if period else []),
            ("alive", int(e.alive.sum())), ("delivered", m.delivered), ("stuck", m.stuck),
            ("collisions", m.collisions),
            ("R₀, R∞ so far", f"{r(result.agent_f[0], 0.0)}, {r(result.agent_f[0], np.inf)} "
                                f"({m.eligible} eligible)"),
            ("R₀, R∞ now", f"{r(born, 0.0)}, {r(born, np.inf)} (all {len(born)} born)")]
    return "| | |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)
