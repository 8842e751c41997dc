"""Batched collision-free local navigation (paper Eq. 1).

``Simulator.step`` moves every alive agent as close to its desired displacement as the
constraints allow: no two discs of radius ``r`` overlap, no agent centre comes within L∞
distance ``r`` of an obstacle (a square footprint against obstacles, so the navigator's free
space is exactly the shortest-path planner's) and nobody leaves the map, at the end of the step
and along the straight motion in between.

Method, an implicit-crowds style integrator (Karamouzas et al. 2017) in three stages:

1. Anticipation: a few damped fixed-point iterations of ``u = u* − ∇E(u)/ξ``, where ``E`` is
   the time-to-collision energy ``k τ^{-p} e^{-τ/τ0}`` of neighbouring pairs evaluated at the
   new velocity (positions of step ``t``); this is the minimiser of ``ξ/2 |u − u*|² + E(u)``.
2. Constraints: ``argmin Σ|d_i − v_i|²`` over half-planes that are sufficient for continuous
   collision freedom. A pair at distance ``ρ ≥ 2r`` with unit normal ``n`` may close at most
   its gap, ``n·(d_i − d_j) ≥ −(ρ − 2r)``, which keeps ``|Δp + γΔd| ≥ 2r`` for all ``γ``;
   each agent takes half of it (``n·d_i ≥ −(ρ − 2r)/2``, ORCA's reciprocity), so the
   constraints decouple per agent. Against each nearby rectangle, the side line of its larger
   axis gap pushed out by ``r``, and a box for the boundary. A few projection sweeps, then each agent scales its
   own step to the largest feasible fraction (closed form). Tangential motion is free, so
   agents in contact slide along each other and along walls, and a blocked agent blocks
   nobody else's motion: no contact cluster is frozen together (DESIGN §7).
3. Guarantee: an exact check along the motion (closed-form pair and segment–rectangle L∞
   distances, skipped when the constraints' own half-planes already bound every motion clear).
   Should rounding leave a violation, only the agents involved halve their step, and are
   stopped after ``max_halvings``; all-still is feasible, so this terminates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from sim import collide


@dataclass(frozen=True)
class CrowdState:
    """Agent state of ``E`` environments with ``N`` agent slots each.

    Shapes:
        positions: [E, N, 2] float64, velocities: [E, N, 2] float64 (the last displacement),
        alive: [E, N] bool. Dead slots are ignored by the navigator.
    """

    positions: torch.Tensor
    velocities: torch.Tensor
    alive: torch.Tensor


@dataclass(frozen=True, kw_only=True)
class NavigatorConfig:
    """Navigator parameters (lengths in blocks, time in steps unless noted).

    Attributes:
        radius: agent radius ``r``.
        v_max: largest displacement per step.
        dt: seconds per step, the time unit of the energy (``k, τ0`` follow Karamouzas 2017).
        k, tau0, p, xi: time-to-collision energy ``k τ^{-p} e^{-τ/τ0}`` and goal weight ``ξ``.
        sensing_radius: pairs farther apart than this feel no anticipatory energy.
        ttc_iterations: fixed-point iterations of the anticipation stage (0 disables it).
        tau_min, disc_min: clamps of the energy's two singularities (seconds, blocks/s).
        avoidance_cap: largest change of the displacement by anticipation, in units of v_max.
        projection_iterations: projection sweeps of the constraint stage.
        relaxation: over-relaxation factor of the sweeps.
        contact_spin: tangential share of a pair's contact correction; both agents of a
            pair turn the same way round each other, so head-on contacts never deadlock.
        perturbation: fixed rotation (radians) of desired velocities that breaks perfect
            symmetry, as RVO2's random perturbation does, but deterministic.
        tolerance: slack of the exact feasibility check (blocks).
        max_halvings: per-agent step halvings before a violating agent is stopped.
        dense_max_agents: above this many slots, neighbours come from a uniform grid.
    """

    radius: float = 0.3
    v_max: float = 0.2
    dt: float = 0.1
    k: float = 1.5
    tau0: float = 3.0
    p: float = 2.0
    xi: float = 2.0
    sensing_radius: float = 2.0
    ttc_iterations: int = 2
    tau_min: float = 0.05
    disc_min: float = 0.1
    avoidance_cap: float = 1.0
    projection_iterations: int = 8
    relaxation: float = 1.0
    contact_spin: float = 0.1
    perturbation: float = 1e-3
    tolerance: float = 1e-9
    max_halvings: int = 4
    dense_max_agents: int = 256

    def __post_init__(self) -> None:
        positive = ("radius", "v_max", "dt", "tau0", "xi", "tau_min", "disc_min", "relaxation")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"NavigatorConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("ttc_iterations", "projection_iterations", "max_halvings", "dense_max_agents"):
            if getattr(self, name) < 0:
                raise ValueError(f"NavigatorConfig.{name} must be >= 0, got {getattr(self, name)}")
        if self.sensing_radius < 2 * self.radius:
            raise ValueError("NavigatorConfig.sensing_radius must be at least 2 * radius")

    @property
    def contact_reach(self) -> float:
        """Centre distance beyond which two agents cannot touch within one step."""
        return 2 * self.radius + 2 * self.v_max + 1e-6


@dataclass
class _Frame:
    """Geometry of the start positions shared by every stage of one step.

    The constraint stage and the check use the same outward unit normals: agent–agent along
    ``dp`` (a fixed axis for coincident centres), agent–rectangle along the offset from the
    rectangle's closest point (the sentinel rectangle is far away and never binds).

    Shapes:
        px, py: [E, N]; pairs, sensed, nx, ny: [E, N, K]; rect (4×), ox, oy, onx, ony,
        o_dist: [E, N, Kr]
    """

    px: torch.Tensor
    py: torch.Tensor
    pairs: collide.Pairs
    sensed: torch.Tensor
    rect: tuple
    nx: torch.Tensor
    ny: torch.Tensor
    onx: torch.Tensor
    ony: torch.Tensor
    o_dist: torch.Tensor


class Simulator:
    """Collision-free navigator for ``E`` environments sharing one map.

    Args:
        width, height: map size in blocks; the boundary is a wall.
        obstacles: rectangles ``(x0, y0, x1, y1)``.
        config: navigator parameters.
        device: torch device of all state tensors.

    Shapes:
        obstacles: [R, 4]
    """

    def __init__(self, width: int, height: int, obstacles: np.ndarray,
                 config: NavigatorConfig = NavigatorConfig(), device: str | torch.device = "cpu"):
        self.width, self.height = int(width), int(height)
        self.config = config
        self.device = torch.device(device)
        rects = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4)
        # Rectangles that can come within reach of an agent whose centre is in block (i, j),
        # padded with a far-away sentinel rectangle so the table is rectangular.
        reach = config.radius + config.v_max + 1e-6
        bx = np.arange(self.width, dtype=np.float64)[:, None, None]
        by = np.arange(self.height, dtype=np.float64)[None, :, None]
        gap_x = np.maximum(0.0, np.maximum(rects[:, 0] - (bx + 1), bx - rects[:, 2]))
        gap_y = np.maximum(0.0, np.maximum(rects[:, 1] - (by + 1), by - rects[:, 3]))
        near = (np.maximum(gap_x, gap_y) <= reach).reshape(self.width * self.height, -1)  # L∞, see _frame
        table = np.full((near.shape[0], max(int(near.sum(1).max(initial=0)), 1)), len(rects))
        for cell in np.flatnonzero(near.any(1)):  # construction only
            hits = np.flatnonzero(near[cell])
            table[cell, : len(hits)] = hits
        padded = np.concatenate([rects, np.full((1, 4), -1e6)])
        # Corners of those rectangles per cell, coordinate first: [4, W*H, Kr].
        self._rect_of_cell = torch.as_tensor(padded[table].transpose(2, 0, 1).copy(), device=self.device)
        self._cell = max(config.sensing_radius, config.contact_reach)
        self._grid = (max(math.ceil(self.width / self._cell), 1), max(math.ceil(self.height / self._cell), 1))
        self._angle_of_slot: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}
        self._park: dict[int, torch.Tensor] = {}

    def _check(self, state: CrowdState, desired: torch.Tensor | None = None) -> None:
        pos, vel, alive = state.positions, state.velocities, state.alive
        assert pos.ndim == 3 and pos.shape[-1] == 2, f"positions must be [E, N, 2], got {tuple(pos.shape)}"
        e, n, _ = pos.shape
        named = {"positions": pos, "velocities": vel} | ({} if desired is None else {"desired": desired})
        for name, t in named.items():
            assert tuple(t.shape) == (e, n, 2), f"{name} must be [E, N, 2] = {(e, n, 2)}, got {tuple(t.shape)}"
            assert t.dtype == torch.float64, f"{name} must be float64, got {t.dtype}"
            assert t.device == self.device, f"{name} is on {t.device}, the simulator on {self.device}"
        assert tuple(alive.shape) == (e, n), f"alive must be [E, N] = {(e, n)}, got {tuple(alive.shape)}"
        assert alive.dtype == torch.bool, f"alive must be bool, got {alive.dtype}"
        assert alive.device == self.device, f"alive is on {alive.device}, the simulator on {self.device}"

    def _frame(self, positions: torch.Tensor, alive: torch.Tensor) -> _Frame:
        """Pairs, obstacle normals and distances at the start of a step."""
        cfg = self.config
        e, n = alive.shape
        # Dead slots are parked far from the map and from each other, so no pair mask is needed.
        p = torch.where(alive.unsqueeze(-1), positions, self._parking(n)).permute(2, 0, 1).contiguous()
        px, py = p[0], p[1]
        pairs = collide.neighbour_pairs(px, py, alive, self._cell, n <= cfg.dense_max_agents, self._grid)
        inv = 1.0 / pairs.dist
        nx, ny = pairs.dpx * inv, pairs.dpy * inv
        if bool((pairs.d2 == 0).any()):
            # Coincident centres (infeasible input only) get a fixed axis, opposite for i and j.
            coincident = pairs.d2 == 0
            later = pairs.slot > torch.arange(n, device=self.device).unsqueeze(1)
            nx = torch.where(coincident, torch.where(later, 1.0, -1.0), nx)
            ny = torch.where(coincident, 0.0, ny)
        bx = px.floor().long().clamp(0, self.width - 1)
        by = py.floor().long().clamp(0, self.height - 1)
        rect = self._rect_of_cell.index_select(1, (bx * self.height + by).view(-1)).view(4, e, n, -1).unbind(0)
        ox, oy = collide.point_rect_offset(px.unsqueeze(2), py.unsqueeze(2), rect)
        # Against obstacles an agent keeps an L∞ clearance r (a square footprint): the free
        # space is then exactly the planner's (rectangles inflated by r with square corners,
        # sim.paths), so no spot the navigator allows has an infinite shortest distance. The
        # constraint's normal is the axis of the larger gap: that side's line, pushed out by r,
        # separates the agent from the inflated rectangle.
        along_x = ox.abs() >= oy.abs()
        o_dist = torch.where(along_x, ox.abs(), oy.abs())
        onx = torch.where(along_x, ox.sign(), 0.0)
        ony = torch.where(along_x, 0.0, oy.sign())
        return _Frame(px, py, pairs, pairs.dist < cfg.sensing_radius, rect, nx, ny, onx, ony, o_dist)

    def _parking(self, n: int) -> torch.Tensor:
        """Where dead slots are put for the pair search: a row far below the map, spaced
        wider than the neighbour cutoff. Shapes: -> [N, 2]"""
        if n not in self._park:
            spacing = 2 * self._cell + 1
            x = -spacing * torch.arange(1, n + 1, dtype=torch.float64, device=self.device)
            self._park[n] = torch.stack((x, torch.full_like(x, -1e6)), -1)
        return self._park[n]

    def step(self, state: CrowdState, desired: torch.Tensor) -> CrowdState:
        """Advance one step towards the desired displacements without any collision.

        Args:
            state: a feasible state (pairs ≥ 2r apart, centres ≥ r from walls and obstacles);
                an infeasible one is never made worse.
            desired: wished displacements; longer than v_max is clipped, non-finite is 0.

        Returns:
            The next state; ``velocities`` are the displacements taken (0 for dead slots).

        Shapes:
            desired: [E, N, 2]
        """
        self._check(state, desired)
        # Inference mode skips autograd bookkeeping on the few hundred small operations of a
        # step (about 15% of it on CPU); what leaves it is made a normal tensor again below.
        with torch.inference_mode():
            disp = self._displacements(state, desired)
        return CrowdState(positions=state.positions + disp, velocities=disp.clone(), alive=state.alive)

    def _displacements(self, state: CrowdState, desired: torch.Tensor) -> torch.Tensor:
        """The collision-free displacements of one step. Shapes: -> [E, N, 2]"""
        cfg = self.config
        alive = state.alive
        f = self._frame(state.positions, alive)
        want = torch.nan_to_num(desired, nan=0.0, posinf=0.0, neginf=0.0)
        wx, wy = want[..., 0], want[..., 1]
        # Only agents with someone to be symmetric with are perturbed, so a lone agent moves
        # exactly as desired.
        crowded = alive & f.sensed.any(2)
        cos, sin = self._turns(alive.shape[1])
        vx = torch.where(alive, torch.where(crowded, cos * wx - sin * wy, wx), 0.0)
        vy = torch.where(alive, torch.where(crowded, sin * wx + cos * wy, wy), 0.0)
        vx, vy = collide.clip(vx, vy, cfg.v_max)
        dx, dy = self._anticipate(f, vx, vy)
        dx, dy = self._project(f, dx, dy).unbind(0)
        dx, dy = self._backtrack(f, torch.where(alive, dx, 0.0), torch.where(alive, dy, 0.0))
        return torch.stack((dx, dy), -1)

    def _turns(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Fixed per-slot rotations in ``±perturbation``: a uniform rotation would keep the
        symmetry of symmetric scenes (a ring stays a ring), so every slot turns differently.
        Slot ``i`` gets the golden-ratio sequence ``frac(i φ)``, mapped to ``[−1, 1]``."""
        if n not in self._angle_of_slot:
            frac = torch.remainder(torch.arange(n, dtype=torch.float64) * 0.6180339887498949, 1.0)
            angle = self.config.perturbation * (2 * frac - 1).to(self.device)
            self._angle_of_slot[n] = (angle.cos(), angle.sin())
        return self._angle_of_slot[n]

    def _anticipate(self, f: _Frame, vx, vy):
        """Damped fixed point of ``u = u* − ∇E(u)/ξ`` (the implicit-crowds minimiser)."""
        cfg = self.config
        if cfg.ttc_iterations == 0:
            return vx, vy
        pairs = f.pairs
        cap = cfg.avoidance_cap * cfg.v_max / cfg.dt
        sx, sy = vx / cfg.dt, vy / cfg.dt
        ux, uy = sx, sy
        for it in range(cfg.ttc_iterations):
            gx, gy = collide.ttc_energy_gradient(
                pairs.dpx, pairs.dpy, ux.unsqueeze(2) - pairs.take(ux), uy.unsqueeze(2) - pairs.take(uy),
                2 * cfg.radius, cfg.k, cfg.tau0, cfg.p, cfg.tau_min, cfg.disc_min, weight=f.sensed, dist2=pairs.d2)
            ax, ay = collide.clip(collide.row_sum(gx) / -cfg.xi, collide.row_sum(gy) / -cfg.xi, cap)
            ux, uy = (sx + ax, sy + ay) if it == 0 else (0.5 * (ux + sx + ax), 0.5 * (uy + sy + ay))
        return collide.clip(ux * cfg.dt, uy * cfg.dt, cfg.v_max)

    def _project(self, f: _Frame, dx, dy):
        """Per-agent projection onto the half-planes that make the whole motion safe."""
        cfg = self.config
        r, relax, spin = cfg.radius, cfg.relaxation, cfg.contact_spin
        # Each agent may close half of a pair's gap (reciprocal responsibility, as in ORCA):
        # the constraints decouple per agent, so shrinking one agent's step never breaks a
        # partner's, and no cluster has to be frozen together. Pairs beyond contact reach
        # have a gap above v_max and never bind; padding has an infinite gap.
        # A tangential share of a pair's correction turns both agents the same way round each
        # other; walls and obstacles push along their normal. Both kinds of half-plane go into
        # one list, so a sweep is a handful of tensor operations.
        nx = torch.cat((f.nx, f.onx), 2)
        ny = torch.cat((f.ny, f.ony), 2)
        gap = torch.cat((0.5 * (f.pairs.dist - 2 * r).clamp_min(0.0), (f.o_dist - r).clamp_min(0.0)), 2)
        # Components first ([2, E, N, ...]): one product, one running sum and one clamp move
        # both components of every agent, and each component stays contiguous.
        push = relax * torch.stack((torch.cat((f.nx - spin * f.ny, f.onx), 2),
                                    torch.cat((f.ny + spin * f.nx, f.ony), 2)))
        lo = torch.stack(((r - f.px).clamp_max(0.0), (r - f.py).clamp_max(0.0)))
        hi = torch.stack(((self.width - r - f.px).clamp_min(0.0), (self.height - r - f.py).clamp_min(0.0)))
        d = torch.stack((dx, dy))
        for _ in range(cfg.projection_iterations):
            # Minus the violation of every half-plane n·d ≥ −gap (0 where it holds).
            short = torch.addcmul(gap, d[0].unsqueeze(2), nx).addcmul_(d[1].unsqueeze(2), ny).clamp_max_(0.0)
            d = (d - collide.row_sum(short * push)).clamp(lo, hi)
            d = d * (cfg.v_max / torch.addcmul(d[0] * d[0], d[1], d[1]).sqrt_().clamp_min_(cfg.v_max))
        # What the sweeps left violated is removed by the largest feasible scale of each
        # agent's own step (closed form; scaling keeps the box and the disc).
        closing = -torch.addcmul(d[0].unsqueeze(2) * nx, d[1].unsqueeze(2), ny)
        ratio = torch.where(closing > gap, gap / closing.clamp_min(collide.TINY), 1.0)
        return d * ratio.amin(2).clamp(0.0, 1.0)

    def _violators(self, f: _Frame, dx, dy) -> torch.Tensor:
        """Agents whose motion breaks a constraint somewhere along the step. Shapes: -> [E, N]

        The exact closed forms are evaluated only when a cheap sufficient test fails for some
        agent: the distance to a convex set is at least the signed distance to any separating
        line, here the constraint stage's own, ``n·(q − c)``, which is linear along the motion,
        so its smaller end value bounds the whole step from below.
        """
        cfg = self.config
        r, tol = cfg.radius, cfg.tolerance
        c = f.pairs
        rx, ry = dx.unsqueeze(2) - c.take(dx), dy.unsqueeze(2) - c.take(dy)
        # Never worse than the start: an already-infeasible pair may stay, not close in.
        limit = (c.dist - 1e-12).clamp_max(2 * r - tol)
        o_limit = (f.o_dist - 1e-12).clamp_max(r - tol)
        ux, uy = dx.unsqueeze(2), dy.unsqueeze(2)
        # The bounds carry a margin far above their rounding, so a pass is a pass exactly.
        loose = c.valid & (c.dist + (rx * f.nx + ry * f.ny) < limit + 1e-12)
        o_loose = f.o_dist + (ux * f.onx + uy * f.ony) < o_limit + 1e-12
        bad = torch.zeros_like(f.px, dtype=torch.bool)
        if bool(loose.any() | o_loose.any()):
            along = collide.pair_min_distance(c.dpx, c.dpy, rx, ry)
            bad = (c.valid & (along < limit)).any(2)
            qx, qy = f.px.unsqueeze(2), f.py.unsqueeze(2)
            bad |= (collide.segment_rect_linf_distance(qx, qy, ux, uy, f.rect) < o_limit).any(2)
        # The map is convex and the motion straight: the end point decides.
        for start, end, size in ((f.px, f.px + dx, self.width), (f.py, f.py + dy, self.height)):
            bad = bad | (end < (start - 1e-12).clamp_max(r - tol))
            bad = bad | (size - end < (size - start - 1e-12).clamp_max(r - tol))
        return bad

    def _backtrack(self, f: _Frame, dx, dy):
        """Per-agent halving of violating steps, then stopping; terminates since still is safe."""
        halvings = torch.zeros_like(dx, dtype=torch.long)
        scale = torch.ones_like(dx)
        sx, sy = dx, dy
        while True:
            bad = self._violators(f, sx, sy)
            if not bool(bad.any()):
                return sx, sy
            halvings = halvings + bad.long()
            scale = torch.where(bad, torch.where(halvings > self.config.max_halvings, 0.0, 0.5 * scale), scale)
            sx, sy = dx * scale, dy * scale

    def clearance(self, before: CrowdState, after: CrowdState | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Smallest pair distance and smallest wall/obstacle clearance, per environment.

        With ``after``, the minima are taken along the straight motion from ``before`` to
        ``after`` (closed form); without it, at ``before``. Pairs farther apart than the
        neighbour cutoff ``max(sensing_radius, contact_reach)`` count as infinitely far, and so
        do obstacles beyond ``r + v_max`` of an agent's block; the boundary is always exact.

        Returns:
            ``(pair, wall)``: feasible means ``pair ≥ 2r`` and ``wall ≥ r``; +inf where no
            alive pair (or agent) is in range.

        Shapes:
            -> [E], [E]
        """
        self._check(before)
        f = self._frame(before.positions, before.alive)
        disp = torch.zeros_like(before.positions) if after is None else after.positions - before.positions
        dx = torch.where(before.alive, disp[..., 0], 0.0)
        dy = torch.where(before.alive, disp[..., 1], 0.0)
        c = f.pairs
        along = collide.pair_min_distance(c.dpx, c.dpy, dx.unsqueeze(2) - c.take(dx), dy.unsqueeze(2) - c.take(dy))
        pair = torch.where(c.valid, along, math.inf).flatten(1)
        qx, qy = f.px.unsqueeze(2), f.py.unsqueeze(2)
        obst = collide.segment_rect_distance(qx, qy, dx.unsqueeze(2), dy.unsqueeze(2), f.rect)
        walls = torch.stack((f.px, f.py, self.width - f.px, self.height - f.py), -1)
        ends = walls + torch.stack((dx, dy, -dx, -dy), -1)
        wall = torch.where(before.alive.unsqueeze(-1), torch.cat((obst, walls, ends), -1), math.inf).flatten(1)
        inf = torch.full((pair.shape[0], 1), math.inf, dtype=torch.float64, device=self.device)
        return torch.cat((pair, inf), 1).amin(1), torch.cat((wall, inf), 1).amin(1)
