"""Episode, the stepper behind rollout: stepped by hand it is rollout; its policy can be swapped live."""

import numpy as np
import pytest

from sim.episode import Episode, EpisodeConfig, rollout
from sim.maps import parse_scenario
from sim.rules import BaselinePolicy, ExpertPolicy
from sim.world import World

# A 4-way crossing of 2-block roads on a 12×12 road map, four groups.
CROSS = {
    "version": 1, "name": "cross", "width": 12, "height": 12,
    "obstacles": [[0, 0, 4, 4], [8, 0, 12, 4], [0, 8, 4, 12], [8, 8, 12, 12]],
    "groups": [{"start": [0.5, 4.5], "goal": [11.5, 7.5]}, {"start": [11.5, 7.5], "goal": [0.5, 4.5]},
               {"start": [7.5, 0.5], "goal": [4.5, 11.5]}, {"start": [4.5, 11.5], "goal": [7.5, 0.5]}],
    "max_agents": 12, "horizon": 120,
}
CONFIG = EpisodeConfig(record=True)


@pytest.fixture
def world_spec():
    spec = parse_scenario(CROSS)
    return World.for_scenario(spec), spec


def _same(a, b):
    assert a.metrics == b.metrics
    assert np.array_equal(a.trajectory.positions, b.trajectory.positions)
    assert np.array_equal(a.trajectory.alive, b.trajectory.alive)


def test_stepping_by_hand_is_rollout_bit_for_bit(world_spec):
    world, spec = world_spec
    episode = Episode(world, spec, BaselinePolicy(world), [3, 4], CONFIG)
    for t in range(spec.horizon):
        assert episode.t == t and not episode.finished
        episode.step()
    assert episode.finished
    _same(episode.result(), rollout(world, spec, BaselinePolicy(world), [3, 4], CONFIG))
    with pytest.raises(RuntimeError, match="episode is over"):
        episode.step()


def test_a_policy_swapped_between_steps_takes_over_at_the_next_step(world_spec):
    world, spec = world_spec
    baseline, expert = BaselinePolicy(world), ExpertPolicy(world)
    switch_at = 50
    calls = []

    def switching(pos, gid):
        calls.append(len(calls))
        return (baseline if len(calls) <= switch_at else expert)(pos, gid)

    expected = rollout(world, spec, switching, [7], CONFIG)
    episode = Episode(world, spec, baseline, [7], CONFIG)
    for _ in range(switch_at):
        episode.step()
    episode.policy = expert
    while not episode.finished:
        episode.step()
    _same(episode.result(), expected)
    assert not np.array_equal(expected.trajectory.positions,
                              rollout(world, spec, baseline, [7], CONFIG).trajectory.positions)


def test_accessors_show_the_live_state(world_spec):
    world, spec = world_spec
    episode = Episode(world, spec, BaselinePolicy(world), [0, 1])
    assert episode.result().metrics[0].born == 0  # a result before any step is empty, not an error
    for _ in range(30):
        episode.step()
    state = episode.state
    assert state.positions.shape == (2, spec.max_agents, 2) and state.alive.shape == (2, spec.max_agents)
    alive = episode.alive
    assert bool(alive.any())
    # Alive agents stand in free space, and their last desired velocity is the policy's.
    assert bool((world.grid.locate(episode.positions)[0][alive] >= 0).all())
    assert bool((episode.desired[~alive] == 0).all())
    assert episode.group[alive].max() < len(spec.groups)
    result = episode.result()
    assert [len(f) for f in result.born_f] == [m.born for m in result.metrics]
