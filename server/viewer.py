"""The viser live viewer (DESIGN §11): a simulation stepped live, drawn top-down in the browser.

One :class:`~sim.episode.Episode` (one environment) advances on a background thread at the
chosen speed; each frame writes the agents' positions, visibility and colours into one batched
mesh inside ``server.atomic()``, so a browser applies a frame whole. Scene nodes (obstacles as one
mesh, the block grid as one set of line segments, goals, agents, rule arrows) are created once
per scenario and then only updated. The GUI picks the scenario and the policy (swapped on the
live episode), plays, pauses, steps, resets and sets the speed, and reads out R_0, R_∞,
delivered and stuck as the episode runs; :class:`server.overlays.Overlays` adds a congestion
heatmap, a plot of delivered / stuck over time and a legend (groups numbered from 1, as in the editor).

Nobody watches a viewer before a browser connects: with ``autoplay`` it plays while at least one
browser is connected and pauses when the last one leaves. Each scenario refits the camera of every
connected browser and the initial camera of those that connect later.

Rule arrows are the policy's own answer at every block centre for the selected group's goal:
``policy(centres, goal)``, the velocity an agent standing there would be given. Any policy
(baseline, expert, learned, a service's map) is drawn the same way, through its one interface;
a timed one at the episode's step, its arrows following the phase (one computation per phase).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import torch
import trimesh
import viser

from server.overlays import Overlays, readout
from server.scene import FLOOR_COLOUR, PALETTE, ArrowCache, fit_camera, grid_segments, obstacle_mesh, policy_period
from sim.episode import Episode
from sim.maps import Scenario, load
from sim.world import World

PolicyFactory = Callable[[World], Callable[[torch.Tensor, torch.Tensor], torch.Tensor]]

FPS = 30.0
MAX_STEPS_PER_FRAME = 8  # a slow machine drops steps instead of falling ever further behind
READOUT_EVERY_S = 0.25  # metrics need shortest distances of every agent: a few times a second is plenty
AGENT_HEIGHT, OBSTACLE_HEIGHT = 0.1, 0.4
START_MODES = ("connect", "play", "paused")  # see serve()


class Viewer:
    """A live episode in a viser scene with its GUI.

    Args:
        server: the viser server to draw into.
        scenarios: label -> scenario file or parsed scenario (the scenario dropdown).
        policies: label -> factory binding a policy to a world (the policy dropdown).
        scenario, policy: the labels to start with.
        seed: the episode's seed (spawn jitter and group order).
        overrides: scenario fields to replace on load, e.g. ``{"max_agents": 240}``.
        autoplay: play while a browser is connected, pause when the last one leaves.
    """

    def __init__(self, server: viser.ViserServer, scenarios: Mapping[str, Path | Scenario],
                 policies: Mapping[str, PolicyFactory], *, scenario: str, policy: str, seed: int = 0,
                 overrides: Mapping[str, object] | None = None, autoplay: bool = False):
        self.server, self.scenarios, self.policies = server, dict(scenarios), dict(policies)
        self.overrides = dict(overrides or {})
        self.playing, self.speed, self.autoplay = False, 30.0, autoplay
        self._lock = threading.RLock()
        self._bound: dict[str, Callable] = {}  # policies bound to the current world
        self._nodes: dict[str, object] = {}
        self._arrows = ArrowCache()
        self._last_readout = 0.0
        self._quiet = False
        self.scenario_label = self.policy_label = ""
        self.last_message = ""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        server.scene.set_up_direction("+z")
        # Software WebGL (headless browsers, remote desktops) is slow with shadows and an HDRI.
        server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        server.scene.configure_environment_map(None)
        self._build_gui(scenario, policy, seed)
        self.load_scenario(scenario)
        self.set_policy(policy)
        server.on_client_connect(self.client_connected)
        server.on_client_disconnect(self.client_disconnected)

    # GUI ----------------------------------------------------------------------------------------

    def _build_gui(self, scenario: str, policy: str, seed: int) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width="large", show_logo=False)
        self.gui_scenario = gui.add_dropdown("Scenario", tuple(self.scenarios), initial_value=scenario)
        self.gui_policy = gui.add_dropdown("Policy", tuple(self.policies), initial_value=policy)
        self.gui_seed = gui.add_number("Seed", seed, step=1)
        self.gui_play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
        self.gui_episode = gui.add_button_group("Episode", ("Step", "Reset"))
        self.gui_speed = gui.add_slider("Steps per second", min=1, max=120, step=1, initial_value=self.speed)
        self.gui_arrows = gui.add_checkbox("Rule arrows", True)
        self.gui_arrow_group = gui.add_dropdown("Arrows toward goal of", ("group 1",))
        self.gui_readout = gui.add_markdown("")
        self.overlays = Overlays(self.server)

        def guarded(fn):
            def callback(event) -> None:
                if self._quiet:  # the viewer itself is setting a control's value
                    return
                try:
                    fn(event)
                except Exception as err:  # a bad choice must not kill the viewer: say why, keep going
                    self._notify(f"{type(err).__name__}: {err}")
            return callback

        self.gui_scenario.on_update(guarded(lambda _: self.load_scenario(self.gui_scenario.value)))
        self.gui_policy.on_update(guarded(lambda _: self.set_policy(self.gui_policy.value)))
        self.gui_play.on_click(lambda _: self.play(not self.playing))
        self.gui_episode.on_click(guarded(lambda e: self.step() if e.target.value == "Step" else self.reset()))
        self.gui_seed.on_update(guarded(lambda _: self.reset()))
        self.gui_speed.on_update(lambda _: setattr(self, "speed", float(self.gui_speed.value)))
        self.gui_arrows.on_update(guarded(lambda _: self._update_arrows()))
        self.gui_arrow_group.on_update(guarded(lambda _: self._update_arrows()))
        self.overlays.gui_heatmap.on_update(guarded(lambda _: self._redraw_overlays()))

    def _notify(self, text: str) -> None:
        self.last_message = text
        for client in self.server.get_clients().values():
            client.add_notification("traffic-rules", text, color="red", auto_close_seconds=8.0)

    # Episode ------------------------------------------------------------------------------------

    def load_scenario(self, label: str) -> None:
        """Load a scenario, rebuild the scene and restart the episode with the current policy.

        A scenario the current policy cannot run on (the expert on a map that is not a road map)
        falls back to the baseline. On an error nothing changes and the dropdown shows the old one.
        """
        with self._lock:
            try:
                source = self.scenarios[label]
                spec = load(source) if isinstance(source, Path) else source
                if not isinstance(spec, Scenario):
                    raise ValueError(f"{label}: a map without groups cannot be simulated")
                spec = spec.model_copy(update=self.overrides) if self.overrides else spec
                world = World.for_scenario(spec)
            except Exception:
                self._show(self.gui_scenario, self.scenario_label or label)
                raise
            self.scenario_label, self.spec, self.world, self._bound = label, spec, world, {}
            self._show(self.gui_scenario, label)
            self._build_scene()
            self.overlays.rebuild(world)
            groups = tuple(f"group {k + 1}" for k in range(len(spec.groups)))  # numbered as in the editor
            self._show(self.gui_arrow_group, groups[0], options=groups)
            if self.policy_label:  # the first load happens before a policy is chosen
                try:
                    policy = self._bind(self.policy_label)
                except Exception as err:
                    self._notify(f"{self.policy_label} cannot run on {label} ({err}); using baseline")
                    self.policy_label, policy = "baseline", self._bind("baseline")
                    self._show(self.gui_policy, "baseline")
                self.reset(policy)
                self._update_arrows()

    def _bind(self, label: str):
        if label not in self._bound:
            self._bound[label] = self.policies[label](self.world)
        return self._bound[label]

    def set_policy(self, label: str) -> None:
        """Swap the policy of the live episode (the next step asks the new one).

        On an error (the expert on a map that is not a road map, a service that refuses) the
        old policy stays and the dropdown shows it again.
        """
        with self._lock:
            try:
                policy = self._bind(label)
            except Exception:
                self._show(self.gui_policy, self.policy_label or label)
                raise
            self.policy_label = label
            self._show(self.gui_policy, label)
            if hasattr(self, "episode"):
                self.episode.policy = policy
            else:
                self.reset(policy)
            self._update_arrows()

    def _show(self, handle, value: str, options: tuple[str, ...] | None = None) -> None:
        """Set a control's value (and options) without running the viewer's callbacks for it."""
        self._quiet = True
        try:
            if options is not None:
                handle.options = options
            handle.value = value
        finally:
            self._quiet = False

    def reset(self, policy=None) -> None:
        """A fresh episode of the current scenario with the seed in the GUI."""
        with self._lock:
            policy = policy or self.episode.policy
            self.episode = Episode(self.world, self.spec, policy, [int(self.gui_seed.value)])
            self.overlays.reset(self.episode)
            self._update_scene(readout=True)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps (fewer at the horizon, where playing stops) and redraw once."""
        with self._lock:
            for _ in range(n):
                if self.episode.finished:
                    self.play(False)
                    break
                self.episode.step()
                self.overlays.record(self.episode)
            if policy_period(self.episode.policy) is not None:  # a timed rule's field moves with the step
                self._update_arrows()
            self._update_scene(readout=not self.playing or self.episode.finished)

    def play(self, on: bool = True) -> None:
        """Start or stop the background loop's stepping; playing a finished episode starts it afresh."""
        if on and self.episode.finished:
            self.reset()
        self.playing = bool(on)
        self.gui_play.label = "Pause" if self.playing else "Play"
        self.gui_play.icon = viser.Icon.PLAYER_PAUSE if self.playing else viser.Icon.PLAYER_PLAY

    # Scene --------------------------------------------------------------------------------------

    def _build_scene(self) -> None:
        spec, scene = self.spec, self.server.scene
        for node in self._nodes.values():
            node.remove()
        self._nodes = {}
        w, h = spec.width, spec.height
        floor = trimesh.creation.box(extents=[w, h, 0.02])
        floor.apply_translation([w / 2, h / 2, -0.011])
        self._nodes["floor"] = scene.add_mesh_simple("/map/floor", floor.vertices, floor.faces, color=FLOOR_COLOUR,
                                                     cast_shadow=False, receive_shadow=False)
        self._nodes["grid"] = scene.add_line_segments("/map/grid", grid_segments(w, h), (200, 200, 200),
                                                      thickness=0.02)
        if len(spec.obstacles):
            vertices, faces = obstacle_mesh(spec.obstacle_array(), OBSTACLE_HEIGHT)
            self._nodes["obstacles"] = scene.add_mesh_simple("/map/obstacles", vertices, faces, color=(90, 90, 100),
                                                             flat_shading=True, cast_shadow=False,
                                                             receive_shadow=False)
        goals = np.array([[*g.goal, 0.02] for g in spec.groups], dtype=np.float32)
        starts = np.array([[*g.start, 0.02] for g in spec.groups], dtype=np.float32)
        colours = PALETTE[np.arange(len(goals)) % len(PALETTE)]
        self._nodes["goals"] = scene.add_point_cloud("/map/goals", goals, colours, point_size=0.9,
                                                     point_shape="diamond", point_shading="flat")
        self._nodes["starts"] = scene.add_point_cloud("/map/starts", starts, colours, point_size=0.5,
                                                      point_shape="square", point_shading="flat")
        disc = trimesh.creation.cylinder(radius=spec.agent.radius, height=AGENT_HEIGHT, sections=24)
        n = spec.max_agents
        self._nodes["agents"] = self._agents = scene.add_batched_meshes_simple(
            "/agents", disc.vertices, disc.faces, batched_wxyzs=np.tile([1.0, 0, 0, 0], (n, 1)),
            batched_positions=np.zeros((n, 3)), batched_scales=np.zeros(n, dtype=np.float32),
            batched_colors=np.tile(PALETTE[0], (n, 1)), lod="off", material="toon3", cast_shadow=False,
            receive_shadow=False)
        self._colour_groups = np.zeros(n, dtype=np.int64)
        self._fit_camera()

    def _fit_camera(self, clients=None) -> None:
        """Frame the map top-down (:func:`server.scene.fit_camera`), y up on screen: the initial
        camera (browsers that connect later, and "Reset View") and each of ``clients`` (default:
        every connected one), fitted to that browser's window.
        """
        w, h = self.spec.width, self.spec.height
        position, look_at, fov = fit_camera(w, h)
        initial = self.server.initial_camera
        initial.fov, initial.position, initial.look_at, initial.up = fov, position, look_at, (0.0, 1.0, 0.0)
        for client in self.server.get_clients().values() if clients is None else clients:
            camera = client.camera
            position, look_at, fov = fit_camera(w, h, aspect=camera.aspect if camera.image_height else 1.6)
            # Order matters: viser moves look_at along with position, so position goes first.
            camera.fov, camera.position = fov, position
            camera.look_at, camera.up_direction = look_at, (0.0, 1.0, 0.0)

    def client_connected(self, client) -> None:
        """A browser arrived: frame the map in its window; with autoplay, the first one starts playing."""
        with self._lock:
            self._fit_camera([client])
            if self.autoplay and not self.playing:
                self.play(True)

    def client_disconnected(self, client) -> None:
        """With autoplay, nobody watching pauses (the next visitor finds the episode where it stopped)."""
        with self._lock:
            if self.autoplay and not self.server.get_clients():
                self.play(False)

    def _update_scene(self, readout: bool = False) -> None:
        e = self.episode
        n = self.spec.max_agents
        xyz = np.empty((n, 3), dtype=np.float32)
        xyz[:, :2] = e.positions[0].numpy()
        xyz[:, 2] = AGENT_HEIGHT / 2
        alive = e.alive[0].numpy()
        group = e.group[0].numpy()
        with self.server.atomic():
            self._agents.batched_positions = xyz
            self._agents.batched_scales = alive.astype(np.float32)  # dead slots shrink to nothing
            if not np.array_equal(group, self._colour_groups):
                self._colour_groups = group.copy()
                self._agents.batched_colors = PALETTE[group % len(PALETTE)]
        now = time.perf_counter()
        if readout or now - self._last_readout >= READOUT_EVERY_S:
            self._last_readout = now
            self.gui_readout.content = self.readout()
            self.overlays.draw()

    def _redraw_overlays(self) -> None:
        with self._lock:
            self.overlays.draw()
            self.overlays.legend()  # which says what the heatmap shows

    def _arrow_group(self) -> int:
        """Index of the group whose goal the arrows point to (the dropdown numbers groups from 1)."""
        return self.gui_arrow_group.options.index(self.gui_arrow_group.value)

    def _update_arrows(self) -> None:
        with self._lock:
            node = self._nodes.pop("arrows", None)
            if node is not None:
                node.remove()
            self.overlays.legend(self.spec.groups, self._arrow_group() if self.gui_arrows.value else None)
            if not self.gui_arrows.value or not hasattr(self, "episode"):
                return
            k = self._arrow_group()
            points = self._arrows.get(self.episode.policy, self.world, int(self.episode.goal_ids[k]), self.episode.t)
            if not len(points):
                return
            colour = (PALETTE[k % len(PALETTE)] * 0.6).astype(np.uint8)  # darker than the agents, to tell apart
            self._nodes["arrows"] = self.server.scene.add_arrows("/rule", points, colour, shaft_radius=0.04,
                                                                 head_radius=0.11, head_length=0.2)

    def agent_positions(self) -> np.ndarray:
        """Positions of the agents drawn now (what the browser shows). Shapes: -> [alive, 2]."""
        shown = np.asarray(self._agents.batched_scales) > 0
        return np.asarray(self._agents.batched_positions)[shown, :2]

    def readout(self) -> str:
        return readout(self.episode, self.policy_label, policy_period(self.episode.policy))  # step, phase, R_0, ...

    # Loop ---------------------------------------------------------------------------------------

    def start(self) -> None:
        """Advance the episode on a background thread while playing, at ``speed`` steps per second."""
        self._thread = threading.Thread(target=self._loop, name="viewer-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def _loop(self) -> None:
        owed, last = 0.0, time.perf_counter()
        next_frame = last
        while not self._stop.is_set():
            now = time.perf_counter()
            if self.playing:
                owed = min(owed + (now - last) * self.speed, MAX_STEPS_PER_FRAME)
                if owed >= 1:
                    n = int(owed)
                    owed -= n
                    try:
                        self.step(n)
                    except Exception as err:  # e.g. a service that went away: pause and say so
                        self.play(False)
                        self._notify(f"{type(err).__name__}: {err}")
            else:
                owed = 0.0
            last = now
            next_frame = max(next_frame + 1 / FPS, time.perf_counter())  # behind: drop, never bunch frames
            self._stop.wait(next_frame - time.perf_counter())


def serve(scenarios: Mapping[str, Path | Scenario], policies: Mapping[str, PolicyFactory], *, scenario: str,
          policy: str, host: str = "127.0.0.1", port: int = 8080, seed: int = 0,
          overrides: Mapping[str, object] | None = None, start: str = "connect") -> None:
    """Run the viewer until interrupted (``traffic-rules view``). ``start``: ``connect`` plays while a browser
    is connected (paused until one connects, and when the last leaves), ``play`` at once, ``paused`` waits."""
    if start not in START_MODES:
        raise ValueError(f"start must be one of {START_MODES}, not {start!r}")
    server = viser.ViserServer(host=host, port=port, label="traffic-rules", verbose=False)
    viewer = Viewer(server, scenarios, policies, scenario=scenario, policy=policy, seed=seed, overrides=overrides,
                    autoplay=start == "connect")
    viewer.play(start == "play")
    viewer.start()
    print(f"viewer at http://{host}:{server.get_port()} (Ctrl-C stops)", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
        server.stop()
