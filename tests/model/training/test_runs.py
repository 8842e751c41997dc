"""The rules of a run directory (model.training.runs) that the CLI and the job worker share.

Each refusal here comes before any training, so these tests train nothing.
"""

import json

import pytest

from model.training.runs import (EvolutionRequest, ImitationRequest, RunError, evolution, imitation, is_test_set,
                                 training_sets)
from model.training.scenarios import spread
from tests.model.conftest import PLUS


@pytest.fixture
def folders(tmp_path):
    for name in ("train", "val"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "plus.json").write_text(json.dumps(PLUS))
    return str(tmp_path / "train"), str(tmp_path / "val")


def test_the_test_set_is_never_a_validation_set(tmp_path, folders):
    train, _ = folders
    assert is_test_set("scenarios/test") and is_test_set("scenarios/test_v1") and is_test_set("scenarios/test_v1/")
    assert is_test_set("scenarios/test_v1/test-000-roads.json")
    assert not any(is_test_set(f"scenarios/{s}") for s in ("rl_train", "validation", "il_train_v1", "test_extra"))
    for held in ("scenarios/test", "scenarios/test_v1"):
        for run, kind in ((imitation, ImitationRequest), (evolution, EvolutionRequest)):
            with pytest.raises(RunError) as err:
                run(kind(out=tmp_path / "out", scenarios=train, validation=held))
            assert err.value.path == held
            assert err.value.reason == "the test set must stay unseen; validate on another set"


def test_defaults_train_on_v2_sets_and_validate_on_validation():
    assert (ImitationRequest(out="o").scenarios, ImitationRequest(out="o").validation) == (
        "scenarios/il_train", "scenarios/validation")
    assert (EvolutionRequest(out="o").scenarios, EvolutionRequest(out="o").validation) == (
        "scenarios/rl_train", "scenarios/validation")


def test_es_validates_apart_from_its_training_set(tmp_path, folders):
    train, _ = folders
    with pytest.raises(RunError, match="validation scenarios must be kept apart from the training set"):
        evolution(EvolutionRequest(out=tmp_path / "out", scenarios=train, validation=train))


def test_a_run_there_is_continued_only_with_resume(tmp_path, folders):
    train, val = folders
    (tmp_path / "out" / "checkpoint").mkdir(parents=True)
    for run, kind in ((imitation, ImitationRequest), (evolution, EvolutionRequest)):
        with pytest.raises(RunError) as err:
            run(kind(out=tmp_path / "out", scenarios=train, validation=val))
        assert str(err.value) == (f"{tmp_path / 'out' / 'checkpoint'}: a run exists there; pass --resume to continue "
                                  "it or choose another --out")


def test_folders_without_scenarios_and_maps_without_groups_are_refused(tmp_path, folders):
    train, val = folders
    (tmp_path / "empty").mkdir()
    with pytest.raises(RunError) as err:
        imitation(ImitationRequest(out=tmp_path / "out", scenarios=str(tmp_path / "empty"), validation=val))
    assert err.value.path is None and str(err.value) == "no training or validation scenarios found"
    plain = {k: PLUS[k] for k in ("version", "name", "width", "height", "obstacles")}
    (tmp_path / "val" / "plain.json").write_text(json.dumps(plain))
    with pytest.raises(RunError, match="a map without groups cannot be simulated"):
        imitation(ImitationRequest(out=tmp_path / "out", scenarios=train, validation=val))


def test_validation_scenarios_spread_over_the_sorted_folder(tmp_path, folders):
    train, _ = folders
    val = tmp_path / "spread"
    val.mkdir()
    for i in range(10):
        (val / f"v-{i:03d}.json").write_text(json.dumps(PLUS | {"name": f"v-{i:03d}"}))
    _, picked = training_sets(ImitationRequest(out=tmp_path / "out", scenarios=train, validation=str(val),
                                               validation_count=4), apart=False)
    assert [s.name for s in picked] == ["v-000", "v-003", "v-006", "v-009"]
    assert spread(range(3), 5) == [0, 1, 2]


def test_a_checkpoint_of_the_one_scenario_es_loop_is_refused_on_resume(tmp_path, folders):
    from model.training.checkpoints import write_checkpoint

    train, val = folders
    write_checkpoint(tmp_path / "out" / "checkpoint", 10, {"es": {}, "config": "{}"})  # no "format": the old loop
    with pytest.raises(RunError, match="checkpoint of format 1.*start a new run") as err:
        evolution(EvolutionRequest(out=tmp_path / "out", scenarios=train, validation=val, resume=True))
    assert err.value.path == tmp_path / "out" / "checkpoint"


@pytest.mark.parametrize("source, init, method", [("models/rl", "rl", "rl-es"), ("models/il", "il", "rl-es-from-il"),
                                                   ("models/rl_from_il", "il", "rl-es-from-il")])
def test_a_start_from_weights_is_pure_rl_only_when_es_alone_made_them(source, init, method):
    # Continuing an earlier ES run's weights uses no expert; weights an expert taught (IL, or
    # ES from IL) make the run the labelled from-IL variant.
    from model.training.rl_start import fresh_evolution
    from model.weights import load

    config, net = fresh_evolution(EvolutionRequest(out="o", init=source, iterations=10))
    assert (config.init, config.init_from) == (init, source)
    assert net.config == load(source)[0].config
    assert ("rl-es-from-il" if config.init == "il" else "rl-es") == method


def test_a_timed_run_from_a_static_rule_starts_as_that_rule(tmp_path):
    from model.grnn import with_period
    from model.training.rl_jobs import all_sizes_curriculum
    from model.training.rl_start import fresh_evolution
    from model.weights import ModelMeta, load, save

    config, net = fresh_evolution(EvolutionRequest(out="o", init="models/rl", iterations=10, period=60,
                                                    curriculum="all"))
    static = load("models/rl")[0]
    assert net.config.period == 60 and net.config.k == static.config.k
    assert config.init == "rl" and config.curriculum == all_sizes_curriculum()
    assert fresh_evolution(EvolutionRequest(out="o", period=30))[1].config.period == 30  # pass-through, timed
    save(tmp_path / "timed", with_period(static, 60), ModelMeta(radius=0.3, v_max=0.2, method="rl-es"))
    assert fresh_evolution(EvolutionRequest(out="o", init=str(tmp_path / "timed"), period=60))[1].config.period == 60
    with pytest.raises(RunError, match="timed rule of period 60 cannot be retrained with period 30"):
        fresh_evolution(EvolutionRequest(out="o", init=str(tmp_path / "timed"), period=30))
    with pytest.raises(RunError, match="curriculum must be 'staged' or 'all'"):
        fresh_evolution(EvolutionRequest(out="o", curriculum="sideways"))


def test_a_resumed_run_keeps_its_period(tmp_path, folders):
    from model.grnn import GRNN, GRNNConfig
    from model.training.rl import RLConfig, initial_state
    from model.training.rl_files import save_checkpoint

    train, val = folders
    config = RLConfig(iterations=4, init="random")
    state = initial_state(GRNN(GRNNConfig(k=2, period=60)), [], config)
    save_checkpoint(tmp_path / "out" / "checkpoint", state, config, GRNNConfig(k=2, period=60))
    with pytest.raises(RunError, match="started with period 60; resume without --period"):
        evolution(EvolutionRequest(out=tmp_path / "out", scenarios=train, validation=val, resume=True, period=30))


def test_validation_runs_set_the_selection_episodes_and_stay_on_resume(tmp_path, folders):
    from model.grnn import GRNN, GRNNConfig
    from model.training.rl import initial_state
    from model.training.rl_files import save_checkpoint
    from model.training.rl_start import fresh_evolution

    config, _ = fresh_evolution(EvolutionRequest(out="o", iterations=4, validation_runs=4, init="random"))
    assert config.validation_runs == 4
    train, val = folders
    save_checkpoint(tmp_path / "out" / "checkpoint", initial_state(GRNN(GRNNConfig(k=2)), [], config), config,
                    GRNNConfig(k=2))
    with pytest.raises(RunError, match="other settings {'validation_runs': 4}"):
        evolution(EvolutionRequest(out=tmp_path / "out", scenarios=train, validation=val, resume=True,
                                   validation_runs=6))


def test_a_guard_must_load_and_stays_on_resume(tmp_path, folders):
    from model.grnn import GRNN, GRNNConfig
    from model.training.rl import initial_state
    from model.training.rl_files import save_checkpoint
    from model.training.rl_start import fresh_evolution

    with pytest.raises(RunError) as err:
        fresh_evolution(EvolutionRequest(out="o", init="random", guard=str(tmp_path / "nowhere")))
    assert err.value.path == str(tmp_path / "nowhere")
    config, _ = fresh_evolution(EvolutionRequest(out="o", iterations=4, init="random", guard="models/rl"))
    assert config.guard == "models/rl"
    train, val = folders
    save_checkpoint(tmp_path / "out" / "checkpoint", initial_state(GRNN(GRNNConfig(k=2)), [], config), config,
                    GRNNConfig(k=2))
    with pytest.raises(RunError, match="other settings {'guard': 'models/rl'}"):
        evolution(EvolutionRequest(out=tmp_path / "out", scenarios=train, validation=val, resume=True,
                                   guard="models/il"))
