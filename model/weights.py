"""Safe save/load of a GRNN: safetensors for the tensors, a JSON sidecar for everything else.

A model directory holds two files (DESIGN §6: nothing that can execute code on load)::

    model.safetensors   the state dict, tensors only
    model.json          {"format_version": 1,
                         "architecture": {"k", "aggregate", "hidden"[, "period"]},
                         "agent": {"radius", "v_max"},
                         "training": {"dataset", "method", "iterations", "rounds", "config"},
                         "metrics": {...}, "parameters": D, "dtype": "float32",
                         "weights_sha256": "...", "git_hash": "...", "date": "..."}

Each file is written to a temporary name and renamed into place, weights first; the sidecar
records the weights' SHA-256, so a reader that catches the directory between the two renames,
or a weights file swapped by hand, is refused rather than paired with the wrong config.
Every refusal is a :class:`WeightsError` that names the file and the reason.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save

from model.grnn import GRNN, GRNNConfig, parameter_count
from sim.files import atomic_write

FORMAT_VERSION = 1
WEIGHTS_FILE = "model.safetensors"
SIDECAR_FILE = "model.json"
_DTYPES = {"float32": torch.float32, "float64": torch.float64}
_TOP_KEYS = {"format_version", "architecture", "agent", "training", "metrics", "parameters", "dtype",
             "weights_sha256", "git_hash", "date"}


class WeightsError(ValueError):
    """A model directory cannot be saved or loaded; the message names the file and the reason."""

    def __init__(self, path: str | os.PathLike, reason: str):
        self.path, self.reason = Path(path), reason
        super().__init__(f"{path}: {reason}")


@dataclass(frozen=True, kw_only=True)
class ModelMeta:
    """What is saved beside the weights, besides the architecture.

    Attributes:
        radius, v_max: agent parameters the model was trained for.
        dataset: training data set (e.g. ``"scenarios/il_train"``).
        method: how it was trained (e.g. ``"IL"``, ``"RL"``, ``"RL from IL"``).
        iterations, rounds: optimiser iterations and DAgger rounds / ES generations.
        metrics: final metrics (e.g. ``{"R0": 0.8, "Rinf": 0.6}``).
        config: the resolved training config (JSON values).
        git_hash, date: filled in by :func:`save`; read back by :func:`load`.
    """

    radius: float
    v_max: float
    dataset: str = ""
    method: str = ""
    iterations: int = 0
    rounds: int = 0
    metrics: Mapping[str, float] = field(default_factory=dict)
    config: Mapping[str, Any] = field(default_factory=dict)
    git_hash: str = ""
    date: str = ""


_TRAINING_KEYS = ("dataset", "method", "iterations", "rounds", "config")


def git_hash(cwd: str | os.PathLike | None = None) -> str:
    """``git rev-parse HEAD`` of the repository holding this code (or ``cwd``), else ``"unknown"``."""
    where = Path(cwd) if cwd is not None else Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True,
                             timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


def save(directory: str | os.PathLike, net: GRNN, meta: ModelMeta) -> Path:
    """Write ``model.safetensors`` and ``model.json`` into ``directory`` (created if missing).

    Args:
        directory: the model directory; existing model files there are replaced.
        net: the trained net.
        meta: training summary; its ``git_hash`` and ``date`` are filled in here when empty.

    Returns:
        The directory.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    state = {name: t.detach().cpu().contiguous() for name, t in net.state_dict().items()}
    blob = st_save(state, metadata={"format_version": str(FORMAT_VERSION)})
    sidecar = {
        "format_version": FORMAT_VERSION,
        "architecture": net.config.to_dict(),
        "agent": {"radius": float(meta.radius), "v_max": float(meta.v_max)},
        "training": {key: _jsonable(getattr(meta, key)) for key in _TRAINING_KEYS},
        "metrics": _jsonable(meta.metrics),
        "parameters": parameter_count(net),
        "dtype": str(net.param_dtype()).removeprefix("torch."),
        "weights_sha256": hashlib.sha256(blob).hexdigest(),
        "git_hash": meta.git_hash or git_hash(),
        "date": meta.date or _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    text = json.dumps(sidecar, indent=2, sort_keys=True, allow_nan=False) + "\n"
    atomic_write(directory / WEIGHTS_FILE, blob)
    atomic_write(directory / SIDECAR_FILE, text.encode())
    return directory


def load(directory: str | os.PathLike) -> tuple[GRNN, ModelMeta]:
    """Read a model directory written by :func:`save`, checking everything before use.

    Returns:
        ``(net, meta)``: the net in eval mode, in the saved dtype.

    Raises:
        WeightsError: a file is missing or unreadable, the sidecar is malformed or of an
            unsupported format version, an architecture key is unknown, the weights are
            corrupted or do not match the sidecar (checksum, tensor names or shapes).
    """
    directory = Path(directory)
    side_path, weights_path = directory / SIDECAR_FILE, directory / WEIGHTS_FILE
    side = _read_sidecar(side_path)
    config = _architecture(side_path, side["architecture"])
    meta = _meta(side_path, side)
    dtype = _DTYPES.get(side.get("dtype"))
    if dtype is None:
        raise WeightsError(side_path, f"dtype must be one of {sorted(_DTYPES)}, got {side.get('dtype')!r}")

    blob = _read(weights_path)
    if hashlib.sha256(blob).hexdigest() != side.get("weights_sha256"):
        raise WeightsError(weights_path, f"checksum does not match {SIDECAR_FILE} (corrupted, or not the "
                                         "weights this sidecar was written with)")
    try:
        state = st_load(blob)
    except (SafetensorError, ValueError, RuntimeError) as err:
        raise WeightsError(weights_path, f"not a readable safetensors file ({err})") from None

    net = GRNN(config).to(dtype)
    expected = net.state_dict()
    missing, unknown = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
    if missing or unknown:
        raise WeightsError(weights_path, f"tensors do not match the architecture in {SIDECAR_FILE}: "
                                         f"missing {missing}, unexpected {unknown}")
    for name, tensor in state.items():
        if tuple(tensor.shape) != tuple(expected[name].shape):
            need = tuple(expected[name].shape)
            raise WeightsError(weights_path, f"tensor {name!r} has shape {tuple(tensor.shape)}, the architecture "
                                             f"in {SIDECAR_FILE} {config.to_dict()} needs {need}")
        if tensor.dtype != dtype:
            raise WeightsError(weights_path, f"tensor {name!r} is {tensor.dtype}, {SIDECAR_FILE} says {dtype}")
        if not torch.isfinite(tensor).all():
            raise WeightsError(weights_path, f"tensor {name!r} has NaN or inf values")
    net.load_state_dict(state)
    return net.eval(), meta


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise WeightsError(path, "file is missing") from None
    except OSError as err:
        raise WeightsError(path, f"cannot be read ({err.strerror})") from None


def _read_sidecar(path: Path) -> dict:
    try:
        side = json.loads(_read(path).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise WeightsError(path, f"not valid JSON ({err})") from None
    if not isinstance(side, dict):
        raise WeightsError(path, "must hold a JSON object")
    version = side.get("format_version")
    if version != FORMAT_VERSION:
        raise WeightsError(path, f"unsupported format_version {version!r} (this code reads {FORMAT_VERSION})")
    unknown = sorted(set(side) - _TOP_KEYS)
    if unknown:
        raise WeightsError(path, f"unknown keys {unknown}")
    for key in ("architecture", "agent", "training"):
        if not isinstance(side.get(key), dict):
            raise WeightsError(path, f"{key!r} must be a JSON object")
    return side


def _architecture(path: Path, arch: dict) -> GRNNConfig:
    known = {f.name for f in fields(GRNNConfig)}
    unknown = sorted(set(arch) - known)
    if unknown:
        raise WeightsError(path, f"unknown architecture keys {unknown} (known: {sorted(known)})")
    # ``period`` came with timed rules: a sidecar without it is a static rule, as every older one is.
    missing = sorted(known - set(arch) - {"period"})
    if missing:
        raise WeightsError(path, f"architecture lacks {missing}")
    try:
        return GRNNConfig(**arch)
    except ValueError as err:
        raise WeightsError(path, f"architecture: {err}") from None


def _meta(path: Path, side: dict) -> ModelMeta:
    agent, training = side["agent"], side["training"]
    if set(agent) != {"radius", "v_max"}:
        raise WeightsError(path, f"'agent' must have exactly 'radius' and 'v_max', got {sorted(agent)}")
    for key in ("radius", "v_max"):
        value = agent[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < math.inf:
            raise WeightsError(path, f"agent.{key} must be a positive number, got {value!r}")
    unknown = sorted(set(training) - set(_TRAINING_KEYS))
    if unknown:
        raise WeightsError(path, f"unknown training keys {unknown}")
    return ModelMeta(radius=agent["radius"], v_max=agent["v_max"], metrics=side.get("metrics", {}),
                     git_hash=side.get("git_hash", ""), date=side.get("date", ""), **training)


def _jsonable(value: Any) -> Any:
    """Plain JSON values (tensors and numpy scalars turned into numbers, NaN/inf into null), or a clear error."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "item") and callable(value.item):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN/inf; a metric that is undefined (no arrivals) is stored as null
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"cannot store {type(value).__name__} in {SIDECAR_FILE}: {value!r}")
