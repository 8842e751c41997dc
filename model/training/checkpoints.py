"""Checkpoints of a training run, shared by DAgger and ES: atomic, checksummed, safe to load.

A checkpoint directory holds one payload and a pointer to it::

    round-NNNN.pt   the payload (tensors and plain values: read back with ``torch.load(weights_only=True)``)
    latest.json     {"round", "file", "sha256"} of the newest payload

The payload is written first and ``latest.json`` only after it, each to a temporary name and
renamed into place, so a run killed at any moment leaves a directory to resume from; a payload
whose checksum does not match its pointer is refused, never loaded.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path

import torch

from sim.files import atomic_write

CHECKPOINT_DIR = "checkpoint"
LATEST = "latest.json"


def write_checkpoint(directory: str | os.PathLike, round_index: int, payload: dict) -> Path:
    """Write ``round-NNNN.pt``, then ``latest.json`` naming it with its SHA-256, then drop older ones.

    Args:
        round_index: the DAgger round or ES iteration the payload continues from.
        payload: tensors and plain values only (read back with ``torch.load(weights_only=True)``).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    blob = buffer.getvalue()
    name = f"round-{round_index:04d}.pt"
    atomic_write(directory / name, blob)
    latest = {"round": round_index, "file": name, "sha256": hashlib.sha256(blob).hexdigest()}
    atomic_write(directory / LATEST, (json.dumps(latest) + "\n").encode())
    for old in directory.glob("round-*.pt"):
        if old.name != name:
            old.unlink(missing_ok=True)
    return directory / name


def read_checkpoint(directory: str | os.PathLike) -> dict:
    """The payload ``latest.json`` names; refused (ValueError) if its checksum does not match."""
    directory = Path(directory)
    latest = json.loads((directory / LATEST).read_text())
    blob = (directory / latest["file"]).read_bytes()
    if hashlib.sha256(blob).hexdigest() != latest["sha256"]:
        raise ValueError(f"{directory / latest['file']}: checksum does not match {LATEST}")
    return torch.load(io.BytesIO(blob), weights_only=True)  # no code runs on load
