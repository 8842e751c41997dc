"""The vectorised parts of the episode loop against plain references: the batched spawn
against one-group-at-a-time spawning, and batch independence on a real test scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.episode import EpisodeConfig, _spawners, rollout
from sim.maps import load
from sim.rules import BaselinePolicy
from sim.world import World

ROOT = Path(__file__).resolve().parents[2]


def sequential_spawners(pos, alive, spots, allowed, limit):
    """The original loop: candidates in rank order, each against everyone alive by then."""
    e_n, g_n = allowed.shape
    out = np.zeros((e_n, g_n), dtype=bool)
    for e in range(e_n):
        taken = [p for p, a in zip(pos[e], alive[e]) if a]
        for k in range(g_n):
            clear = all(np.linalg.norm(q - spots[e, k]) >= limit for q in taken)
            if allowed[e, k] and clear and len(taken) < pos.shape[1]:
                out[e, k] = True
                taken.append(spots[e, k])
    return out


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 4), st.integers(1, 6), st.integers(1, 8))
def test_batched_spawn_equals_one_group_at_a_time(seed, n_env, n_groups, n_slots):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 3, (n_env, n_slots, 2))
    alive = rng.random((n_env, n_slots)) < 0.5
    # Spots often close to each other and to agents, so clashes and full envs do happen.
    spots = rng.uniform(0, 3, (n_env, n_groups, 2))
    allowed = rng.random((n_env, n_groups)) < 0.8
    limit = 0.6
    t = {k: torch.as_tensor(v) for k, v in dict(pos=pos, alive=alive, spots=spots, allowed=allowed).items()}
    between = torch.linalg.vector_norm(t["spots"].unsqueeze(-2) - t["spots"].unsqueeze(-3), dim=-1)
    clash = (between < limit).tril(-1)
    got = _spawners(t["pos"], t["alive"], t["spots"], t["allowed"].clone(), clash, limit)
    assert np.array_equal(got.numpy(), sequential_spawners(pos, alive, spots, allowed, limit))


def test_environment_depends_only_on_its_seed_on_a_test_scenario():
    spec = load(ROOT / "scenarios" / "test" / "test-005.json")
    spec = spec.model_copy(update={"horizon": 150})
    world = World.for_scenario(spec)
    batch = rollout(world, spec, BaselinePolicy(world), seeds=[3, 1, 4, 5], config=EpisodeConfig(record=True))
    alone = rollout(world, spec, BaselinePolicy(world), seeds=[1], config=EpisodeConfig(record=True))
    a, b = batch.trajectory, alone.trajectory
    assert np.array_equal(a.alive[:, 1], b.alive[:, 0])
    live = a.alive[:, 1, :, None]
    assert np.array_equal(np.where(live, a.positions[:, 1], 0), np.where(live, b.positions[:, 0], 0))
    assert batch.metrics[1] == alone.metrics[0]
