"""The compiled and batched parts of the episode loop against plain references: the spawn
kernel against one-group-at-a-time spawning, and batch independence on a real test scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.episode import EpisodeConfig, rollout
from sim._episode_kernel import spawn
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
def test_spawn_kernel_equals_one_group_at_a_time(seed, n_env, n_groups, n_slots):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 3, (n_env, n_slots, 2))
    alive = rng.random((n_env, n_slots)) < 0.5
    # Spots (in rank order) often close to each other and to agents, so clashes and full
    # environments do happen.
    spots = rng.uniform(0, 3, (n_env, n_groups, 2))
    allowed = rng.random((n_env, n_groups)) < 0.8
    limit = 0.6
    # One step (T = 1); each environment tries the groups in its own order, and a group at its
    # cap of 1 stands for a candidate that is not allowed.
    order = np.stack([rng.permutation(n_groups) for _ in range(n_env)])
    spawned = np.zeros((n_env, n_groups), dtype=np.int64)
    np.put_along_axis(spawned, order, np.where(allowed, 0, 1), 1)
    clash = np.tril(np.linalg.norm(spots[:, :, None] - spots[:, None], axis=-1) < limit, -1)
    new_pos, new_alive, group = pos.copy(), alive.copy(), np.full((n_env, n_slots), -1)
    zeros_f, zeros_i = np.zeros((n_env, n_slots)), np.zeros((n_env, n_slots), dtype=np.int64)
    n_new = spawn(0, limit, order[:, None], spots[:, None], rng.random((n_env, 1, n_groups)), clash[:, None],
                  np.ones(n_groups, dtype=np.int64), new_pos, np.zeros_like(pos), new_alive, group,
                  zeros_i.copy(), zeros_f.copy(), zeros_f.copy(), zeros_i.copy(), spawned)
    want = sequential_spawners(pos, alive, spots, allowed, limit)
    assert n_new == want.sum()
    for e in range(n_env):
        # The j-th spawner takes the j-th dead slot; everyone alive before stays put.
        fresh = new_alive[e] & ~alive[e]
        assert np.array_equal(new_pos[e][fresh], spots[e][want[e]])
        assert np.array_equal(group[e][fresh], order[e][want[e]])
        assert np.array_equal(new_pos[e][alive[e]], pos[e][alive[e]])
        assert np.array_equal(spawned[e][order[e][want[e]]], np.ones(want[e].sum()))


def test_environment_depends_only_on_its_seed_on_a_test_scenario():
    spec = load(ROOT / "scenarios" / "test_v1" / "test-005.json")
    spec = spec.model_copy(update={"horizon": 150})
    world = World.for_scenario(spec)
    batch = rollout(world, spec, BaselinePolicy(world), seeds=[3, 1, 4, 5], config=EpisodeConfig(record=True))
    alone = rollout(world, spec, BaselinePolicy(world), seeds=[1], config=EpisodeConfig(record=True))
    a, b = batch.trajectory, alone.trajectory
    assert np.array_equal(a.alive[:, 1], b.alive[:, 0])
    live = a.alive[:, 1, :, None]
    assert np.array_equal(np.where(live, a.positions[:, 1], 0), np.where(live, b.positions[:, 0], 0))
    assert batch.metrics[1] == alone.metrics[0]
