"""A training run directory from start to end: what ``traffic-rules train-il|train-rl`` and the
service's job worker both call (DESIGN §9).

:func:`imitation` (DAgger) and :func:`evolution` (ES) take a frozen request, start a fresh run in
``request.out`` or continue the one there, train with the loop's hooks writing the directory
(see :mod:`model.training.imitation` and :mod:`model.training.rl` for its files) and report
progress to a :class:`~model.training.progress.Progress`. The rules they keep:

- the validation folder is never the test set (:func:`is_test_set`), and ES validates on
  another folder than it trains on;
- a directory that holds a run is continued only when ``resume`` is asked for, and a continued
  run keeps its settings: of the overrides only its length (``rounds``, ``iterations``) may
  change, anything else would be another run;
- ``init`` of ES is ``pass-through``, ``random`` or a model directory (IL weights: the run is
  labelled ``rl-es-from-il``).

A refusal is a :class:`RunError` naming the file or folder at fault; Ctrl-C is an
:class:`Interrupted` whose message says where to resume from. The checks run in the order the
command has always run them, so the first message a user sees stays the same.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import torch

from model.grnn import GRNN
from model.training.checkpoints import CHECKPOINT_DIR, LATEST
from model.training.errors import RunError
from model.training.progress import Progress, Quiet
from model.training.scenarios import spread
from sim.maps import MapError, Scenario
from sim.maps import load as load_spec

TEST_SET = "scenarios/test"
# Held out from every training choice: the v2 test set and the v1 one (paper-style, 30 scenarios).
TEST_SETS = (TEST_SET, "scenarios/test_v1")
UNSEEN = "the test set must stay unseen; validate on another set"


class Interrupted(Exception):
    """Ctrl-C during training; the message says what the directory holds and how to continue."""


@dataclass(frozen=True, kw_only=True)
class _Request:
    out: str | os.PathLike
    scenarios: str
    validation: str
    validation_count: int
    resume: bool = False
    threads: int = 1  # torch CPU threads; the net's ops are tiny, two threads on two cores ran 4× slower
    iterations: int | None = None
    horizon: int | None = None
    lr: float | None = None
    seed: int | None = None


@dataclass(frozen=True, kw_only=True)
class ImitationRequest(_Request):
    """A DAgger run. The optional settings override :class:`~model.training.imitation.DaggerConfig`'s
    defaults (``iterations`` are Adam steps per round); None keeps them.

    Attributes:
        out: the run directory.
        scenarios: training scenario folder (its name is recorded as the model's data set).
        validation: held-out validation folder, of which ``validation_count`` are used, spread over
            families and sizes (``spread``).
        resume: continue the run in ``out``.
    """

    scenarios: str = "scenarios/il_train"
    validation: str = "scenarios/validation"
    validation_count: int = 6
    rounds: int | None = None
    scenarios_per_round: int | None = None
    runs_per_scenario: int | None = None


@dataclass(frozen=True, kw_only=True)
class EvolutionRequest(_Request):
    """An ES run. The optional settings override :class:`~model.training.rl.RLConfig`'s defaults;
    ``lr`` is η before iteration 5000 (and caps the later one).

    Attributes:
        init: ``"pass-through"``, ``"random"`` or a model directory to start from.
        backend: ``"inprocess"`` or ``"ray"`` (``workers`` actors).
        validation_count: validation scenarios, spread over families and sizes; the checkpoint
            that ships is selected on them (do-no-harm per scenario), hence more than IL's.
        scenarios_per_iteration: training scenarios each candidate's fitness averages over.
        validation_runs: seeds per validation scenario (default 2); with ``validation_count``
            it sets how many episodes each selection rests on.
        curriculum: ``"staged"`` (small maps first, :func:`~model.training.rl_jobs.default_curriculum`)
            or ``"all"`` (every size from iteration 0, for a run that starts from a trained rule).
        period: train a timed rule (DESIGN §12) with this cycle in steps. From a static model
            (``init`` a directory) the phase weights start at zero, so iteration 0 is that rule.
        guard: a model directory the shipped θ must not fall behind in any family of the
            validation set (:func:`~model.training.selection.select`); None: no guard.
        guard_weight: λ > 0 also rolls the guard out on the training scenarios and weighs those
            where the candidates are behind it ``1 + λ`` times (:mod:`model.training.rl_guard`).
    """

    scenarios: str = "scenarios/rl_train"
    validation: str = "scenarios/validation"
    validation_count: int = 14
    population: int | None = None
    scenarios_per_iteration: int | None = None
    init: str = "pass-through"
    backend: str = "inprocess"
    workers: int = 2
    validation_runs: int | None = None
    curriculum: str = "staged"
    period: int | None = None
    guard: str | None = None
    guard_weight: float | None = None


@dataclass(frozen=True)
class RunResult:
    """How a run ended: ``done`` rounds or iterations, the last validation scores, a summary line."""

    out: Path
    done: int
    validation: dict | None
    summary: str | None


def is_test_set(folder: str | os.PathLike) -> bool:
    """Whether ``folder`` is (inside) a test set (``TEST_SETS``), which no training choice may see.

    Compared by path components, so ``scenarios/test_v1`` is a test set in its own right and
    ``scenarios/test_extra`` is not one.
    """
    parts = Path(folder).resolve().parts
    held = {tuple(Path(t).parts) for t in TEST_SETS}
    return any(parts[i:i + 2] in held for i in range(len(parts) - 1))


def _scenarios(folder: str) -> list[Scenario]:
    """The scenarios of a folder (its ``*.json``, sorted), or of one file."""
    path = Path(folder)
    specs = []
    for file in sorted(path.glob("*.json")) if path.is_dir() else [path]:
        try:
            spec = load_spec(file)
        except MapError as err:
            raise RunError(file, str(err)) from None
        if not isinstance(spec, Scenario):
            raise RunError(file, 'a map without groups cannot be simulated (add "groups")')
        specs.append(spec)
    return specs


def training_sets(request: _Request, apart: bool) -> tuple[list[Scenario], list[Scenario]]:
    """``(train, validation)`` of a request; with ``apart`` the two folders must differ."""
    if is_test_set(request.validation):
        raise RunError(request.validation, UNSEEN)
    if apart and Path(request.validation).resolve() == Path(request.scenarios).resolve():
        raise RunError(request.validation, "validation scenarios must be kept apart from the training set")
    train_set = _scenarios(request.scenarios)
    validation = spread(_scenarios(request.validation), request.validation_count)
    if not train_set or not validation:
        raise RunError(None, "no training or validation scenarios found")
    return train_set, validation


def _checkpoint(out: Path, resume: bool) -> Path | None:
    """The checkpoint to continue from, None for a fresh run; a run there without ``resume`` is refused."""
    checkpoint = out / CHECKPOINT_DIR
    if resume and (checkpoint / LATEST).exists():
        return checkpoint
    if checkpoint.exists() and not resume:
        raise RunError(checkpoint, "a run exists there; pass --resume to continue it or choose another --out")
    return None


def _unchanged(checkpoint: Path, given: dict, saved: dict) -> None:
    """Refuse a resume whose settings ``given`` differ from those the run was started with."""
    clash = {k: saved[k] for k, v in given.items() if saved[k] != v}
    if clash:
        raise RunError(checkpoint, f"the run was started with other settings {clash}; resume without them")


def _train(progress: Progress, run: Callable, interrupted: Callable[[], str], cleanup: Callable | None = None):
    """``run()`` with the progress closed at its end; Ctrl-C becomes :class:`Interrupted`."""
    try:
        result = run()
    except KeyboardInterrupt:
        progress.close()
        raise Interrupted(interrupted()) from None
    finally:
        if cleanup is not None:
            cleanup()
    progress.close()
    return result


def _result(out: Path, done: int, unit: str, last: dict | None, plot: str) -> RunResult:
    summary = None if last is None else (f"{done} {unit}; validation R_0 {last['R0']:.3f}, R_∞ {last['Rinf']:.3f}; "
                                         f"weights, history.json and {plot} in {out}")
    return RunResult(out, done, last, summary)


def _left_out(r: dict) -> str:
    """``nonfinite`` episodes by kind; histories written before the split only have the total."""
    if "unscored" not in r:
        return f"{r['nonfinite']} episodes with undefined or -inf R_∞"
    return f"{r['unscored']} unscored (no eligible agent), {r['minus_inf']} with R_∞ = -inf"


def _round_line(r: dict) -> str:
    return (f"round {r['round']:>3}  β {r['beta']:.3f}  data {r['dataset']} (+{r['new_samples']})  "
            f"loss {r['loss_before']:.4f} -> {r['loss_after']:.4f}  val loss {r['val_loss']:.4f}  "
            f"R_0 {r['R0']:.3f}  R_∞ {r['Rinf']:.3f}"
            + (f" (left out of R: {_left_out(r)})  " if r["nonfinite"] else "  ")
            + f"[rollout {r['rollout_s']:.0f} s, fit {r['train_s']:.0f} s, validate {r['validate_s']:.0f} s]")


def imitation(request: ImitationRequest, progress: Progress | None = None) -> RunResult:
    """Start or continue a DAgger run in ``request.out`` and train it to its last round.

    Raises:
        RunError: a rule above refuses the request, or a scenario file is invalid.
        Interrupted: Ctrl-C; ``out`` holds the last completed round.
    """
    from model.training.il_files import load_checkpoint, output_hooks
    from model.training.imitation import DaggerConfig, Hooks, initial_state, train

    progress = progress or Quiet()
    torch.set_num_threads(request.threads)
    out = Path(request.out)
    given = {k: v for k, v in {"rounds": request.rounds, "scenarios_per_round": request.scenarios_per_round,
                               "iterations": request.iterations, "seed": request.seed,
                               "runs_per_scenario": request.runs_per_scenario, "lr": request.lr,
                               "horizon": request.horizon}.items() if v is not None}
    checkpoint = _checkpoint(out, request.resume)
    if checkpoint is not None:
        state, saved = load_checkpoint(checkpoint)
        _unchanged(checkpoint, {k: v for k, v in given.items() if k != "rounds"},
                   {k: getattr(saved, k) for k in given})
        config = replace(saved, **({"rounds": given["rounds"]} if "rounds" in given else {}))
    else:
        config = DaggerConfig(**given)
        state = initial_state(config)
    train_set, validation = training_sets(request, apart=False)
    agent = train_set[0].agent

    progress.start(total=config.rounds, done=state.round, desc="DAgger", unit="round")

    def on_iteration(round_index: int, it: int, loss: float) -> None:
        if it % 50 == 0:
            progress.status(f"round {round_index} fit {it}/{config.iterations} loss {loss:.4f}")

    def on_phase(round_index: int, text: str) -> None:
        progress.status(f"round {round_index} {text}")

    def on_round(state, r: dict) -> None:
        progress.advance(_round_line(r))

    hooks = Hooks(on_round=[*output_hooks(out, config, request.scenarios, agent.radius, agent.v_max), on_round],
                  on_iteration=on_iteration, on_phase=on_phase)
    state = _train(progress, lambda: train(train_set, validation, config, state=state, hooks=hooks),
                   lambda: f"interrupted in round {state.round}; {out} holds the last completed round, "
                           "continue with --resume")
    return _result(out, state.round, "rounds", state.history[-1] if state.history else None, "il_convergence.png")


def evolution(request: EvolutionRequest, progress: Progress | None = None) -> RunResult:
    """Start or continue an ES run in ``request.out`` and train it to its last iteration.

    Raises:
        RunError: a rule above refuses the request, a scenario file is invalid, or ``init``
            names a directory without loadable weights.
        Interrupted: Ctrl-C; ``out`` holds the last checkpoint.
    """
    from model.training.rl import Hooks, train
    from model.training.rl_files import CheckpointFormatError, load_checkpoint, output_hooks
    from model.training.rl_start import fresh_evolution

    progress = progress or Quiet()
    torch.set_num_threads(request.threads)
    out = Path(request.out)
    train_set, validation = training_sets(request, apart=True)
    state = None
    checkpoint = _checkpoint(out, request.resume)
    if checkpoint is not None:
        try:
            state, config, architecture = load_checkpoint(checkpoint)
        except CheckpointFormatError as err:
            raise RunError(checkpoint, str(err).partition(": ")[2]) from None
        given = {k: v for k, v in {"seed": request.seed, "horizon": request.horizon,
                                   "population": request.population, "lr": request.lr,
                                   "scenarios_per_iteration": request.scenarios_per_iteration,
                                   "validation_runs": request.validation_runs,
                                   "guard": request.guard, "guard_weight": request.guard_weight}.items()
                 if v is not None}
        _unchanged(checkpoint, given, {"seed": config.seed, "horizon": config.horizon,
                                       "population": config.es.population, "lr": config.es.lr,
                                       "scenarios_per_iteration": config.scenarios_per_iteration,
                                       "validation_runs": config.validation_runs, "guard": config.guard,
                                       "guard_weight": config.guard_weight})
        if request.period is not None and request.period != architecture.period:
            raise RunError(checkpoint, f"the run was started with period {architecture.period}; resume without "
                                       "--period")
        if request.iterations is not None:
            config = replace(config, iterations=request.iterations)
        net = GRNN(architecture)
    else:
        config, net = fresh_evolution(request)
    agent = train_set[0].agent
    evaluator = None
    if request.backend == "ray":
        from model.training.rl_ray import RayEvaluator

        if config.guard_weight:
            raise RunError(None, "--guard-weight runs in process only; leave out --backend ray")

        evaluator = RayEvaluator(net, train_set, config, workers=request.workers)

    progress.start(total=config.iterations, done=state.es.iteration if state else 0, desc="ES", unit="it")
    shown = {"val": ""}

    def on_phase(t: int, text: str) -> None:
        progress.status(f"it {t} {text}")

    def on_iteration(st, r: dict) -> None:
        line = None
        if st.validation and st.validation[-1]["iteration"] >= r["iteration"]:
            v = st.validation[-1]
            shown["val"] = f"val R_0 {v['R0']:.3f} R_∞ {v['Rinf']:.3f}"
            line = (f"it {v['iteration']:>5}  validation R_0 {v['R0']:.3f}  R_∞ {v['Rinf']:.3f}  "
                    f"stuck {v['stuck']:.1f}  collisions {v['collisions']}")
        if "note" in r:  # scenarios left out of this iteration's fitness are shown, never silent
            line = (line + "\n" if line else "") + f"it {r['iteration']:>5}  {r['note']}: {', '.join(r['skipped'])}"
        progress.advance(line)
        progress.status(f"reward {r['reward_mean']:.3f} (max {r['reward_max']:.3f})  {shown['val']}  "
                        f"α {r['alpha']:.2f}  η {r['lr']:.0e}")

    hooks = Hooks(on_iteration=[*output_hooks(out, config, net, request.scenarios, agent.radius, agent.v_max),
                                on_iteration], on_phase=on_phase)
    state = _train(progress, lambda: train(net, train_set, validation, config, state=state, evaluator=evaluator,
                                           hooks=hooks),
                   lambda: f"interrupted; {out} holds the last checkpoint (every {config.checkpoint_every} "
                           "iterations), continue with --resume",
                   cleanup=getattr(evaluator, "close", None))
    result = _result(out, state.es.iteration, "iterations", state.validation[-1] if state.validation else None,
                     "rl_convergence.png")
    if result.summary is None or state.best is None:
        return result
    best = state.best
    return replace(result, summary=f"{result.summary}; model.safetensors is iteration {best['iteration']} "
                                   f"(R_∞ {best['Rinf']:.3f}: {best['reason']})")
