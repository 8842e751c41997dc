"""The files of an ES run directory (see :mod:`model.training.rl` for the layout): checkpoints
that resume bit for bit, the history, the plot and the selected weights.

Checkpoints carry :data:`CHECKPOINT_FORMAT`; those of the one-scenario-per-iteration loop (no
format) are refused with :class:`CheckpointFormatError` rather than continued under another
algorithm (their ``model.safetensors`` still loads and evaluates as before).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

from model.grnn import GRNN, GRNNConfig, fill_parameters
from model.training.checkpoints import CHECKPOINT_DIR, read_checkpoint, write_checkpoint
from model.training.es import from_state_dict, state_dict
from model.training.plots import plot_evolution
from model.training.rl import RLConfig, RLState
from model.weights import ModelMeta, save
from sim.files import atomic_write

CHECKPOINT_FORMAT = 2


def save_checkpoint(directory: str | os.PathLike, state: RLState, config: RLConfig, architecture: GRNNConfig) -> Path:
    payload = {"format": CHECKPOINT_FORMAT, "es": state_dict(state.es), "config": json.dumps(config.to_dict()),
               "architecture": architecture.to_dict(), "history": json.dumps(state.history),
               "reference": json.dumps(state.reference), "validation": json.dumps(state.validation),
               "best": json.dumps(state.best)}
    if state.best_theta is not None:
        payload["best_theta"] = state.best_theta
    return write_checkpoint(directory, state.es.iteration, payload)


class CheckpointFormatError(ValueError):
    """A checkpoint written by another version of the ES loop, which this one cannot continue."""


def load_checkpoint(directory: str | os.PathLike) -> tuple[RLState, RLConfig, GRNNConfig]:
    """The state to continue from, its config and architecture (checksum verified).

    Raises:
        CheckpointFormatError: the checkpoint predates multi-scenario fitness (one scenario per
            iteration, no curriculum, no selection); continuing it would silently change the
            algorithm halfway, so it is refused (its ``model.safetensors`` still loads).
    """
    payload = read_checkpoint(directory)
    if payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointFormatError(
            f"{directory}: checkpoint of format {payload.get('format', 1)}, this ES loop continues format "
            f"{CHECKPOINT_FORMAT} only (one scenario per iteration before, several now); its weights still "
            "load, start a new run (e.g. --init with that run directory) instead of --resume")
    state = RLState(es=from_state_dict(payload["es"]), history=json.loads(payload["history"]),
                    reference=json.loads(payload["reference"]), validation=json.loads(payload["validation"]),
                    best=json.loads(payload["best"]), best_theta=payload.get("best_theta"))
    return state, RLConfig.from_dict(json.loads(payload["config"])), GRNNConfig(**payload["architecture"])


def output_hooks(out: str | os.PathLike, config: RLConfig, net: GRNN, dataset: str, radius: float,
                 v_max: float) -> list[Callable[[RLState, dict], None]]:
    """``on_iteration`` hooks that keep ``out`` (see the module docstring)."""
    out = Path(out)
    method = "rl-es-from-il" if config.init == "il" else "rl-es"

    def files(state: RLState, report: dict) -> None:
        t = state.es.iteration
        # Also right after a validation (run before iteration t − 1): a run stopped before its next
        # checkpoint would otherwise lose that score from history.json and ship the θ selected before it.
        validated = bool(state.validation) and state.validation[-1]["iteration"] == t - 1
        if t % config.checkpoint_every and t != config.iterations and not validated:
            return
        save_checkpoint(out / CHECKPOINT_DIR, state, config, net.config)
        record = {"config": config.to_dict(), "dataset": dataset, "reference": state.reference,
                  "validation": state.validation, "best": state.best, "iterations": state.history}
        atomic_write(out / "history.json", (json.dumps(record, allow_nan=True) + "\n").encode())
        plot_evolution(state.validation, state.history, state.reference, out / "rl_convergence.png")
        # Ship the selected θ; before any validation has selected one, the current θ.
        chosen = state.best_theta if state.best_theta is not None else state.es.theta
        model = GRNN(net.config)
        fill_parameters(model, chosen)
        at = state.best["iteration"] if state.best else None
        scores = next((v for v in state.validation if v["iteration"] == at), {})
        metrics = {k: scores[k] for k in ("R0", "Rinf", "R0_std", "Rinf_std") if k in scores}
        meta = ModelMeta(radius=radius, v_max=v_max, dataset=dataset, method=method, iterations=t, rounds=t,
                         # why this θ was selected is in history.json ("best"); the sidecar keeps numbers
                         metrics={**metrics, "validated_at": scores.get("iteration", 0),
                                  "passes_do_no_harm": float(bool(state.best and state.best["passes_do_no_harm"]))},
                         config=config.to_dict())
        (out / "best").mkdir(parents=True, exist_ok=True)
        save(out / "best", model, meta)
        save(out, model, meta)

    return [files]
