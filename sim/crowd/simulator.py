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

The stages run as compiled loops over agents (``sim.crowd._navigator_kernel``, numba, CPU only), not
as batched tensor operations: with tens of agents per environment those were bound by the cost
of each operation, not by the arithmetic. Every sum over an agent's neighbours runs in ascending
slot order, so a step's bits depend neither on the batch nor on the neighbour search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

import sim.crowd._navigator_kernel as navigator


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


class Simulator:
    """Collision-free navigator for ``E`` environments sharing one map.

    Args:
        width, height: map size in blocks; the boundary is a wall.
        obstacles: rectangles ``(x0, y0, x1, y1)``.
        config: navigator parameters.
        device: torch device of all state tensors; the compiled step runs on the CPU, so
            anything else is refused.

    Shapes:
        obstacles: [R, 4]
    """

    def __init__(self, width: int, height: int, obstacles: np.ndarray,
                 config: NavigatorConfig = NavigatorConfig(), device: str | torch.device = "cpu"):
        self.width, self.height = int(width), int(height)
        self.config = config
        self.device = torch.device(device)
        if self.device.type != "cpu":
            raise ValueError(f"Simulator runs on the CPU (compiled kernels, sim.crowd._navigator_kernel), got {self.device}")
        self._rects = np.ascontiguousarray(np.asarray(obstacles, dtype=np.float64).reshape(-1, 4))
        rects = self._rects
        # Rectangles that can come within reach of an agent whose centre is in block (i, j),
        # padded with len(rects) so the table is rectangular.
        reach = config.radius + config.v_max + 1e-6
        bx = np.arange(self.width, dtype=np.float64)[:, None, None]
        by = np.arange(self.height, dtype=np.float64)[None, :, None]
        gap_x = np.maximum(0.0, np.maximum(rects[:, 0] - (bx + 1), bx - rects[:, 2]))
        gap_y = np.maximum(0.0, np.maximum(rects[:, 1] - (by + 1), by - rects[:, 3]))
        near = (np.maximum(gap_x, gap_y) <= reach).reshape(self.width * self.height, -1)  # L∞, as the constraints
        table = np.full((near.shape[0], max(int(near.sum(1).max(initial=0)), 1)), len(rects), dtype=np.int64)
        for cell in np.flatnonzero(near.any(1)):  # construction only
            hits = np.flatnonzero(near[cell])
            table[cell, : len(hits)] = hits
        self._rects_of_block = table
        self._cutoff = float(max(config.sensing_radius, config.contact_reach))
        # Always floats, so the kernel has one compiled signature whatever types config holds.
        self._params = tuple(float(getattr(config, name)) for name in navigator.PARAMS)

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

    def _dense(self, n: int) -> bool:
        """All-pairs neighbour scan (tens of agents) rather than the uniform grid; same result."""
        return n <= self.config.dense_max_agents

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
        disp = torch.from_numpy(navigator.step(
            _array(state.positions), _array(state.alive), _array(desired), self.width, self.height, self._rects,
            self._rects_of_block, self._dense(state.alive.shape[1]), self._cutoff, self._params))
        return CrowdState(positions=state.positions + disp, velocities=disp, alive=state.alive)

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
        pos = _array(before.positions)
        disp = np.zeros_like(pos) if after is None else _array(after.positions - before.positions)
        pair, wall = navigator.clearance(pos, _array(before.alive), disp, self.width, self.height, self._rects,
                                         self._rects_of_block, self._dense(pos.shape[1]), self._cutoff)
        return torch.from_numpy(pair), torch.from_numpy(wall)


def _array(t: torch.Tensor) -> np.ndarray:
    """The tensor's memory as a C-contiguous array (no copy when it already is one), the
    layout the kernels are compiled for."""
    return np.ascontiguousarray(t.numpy())
