"""What the commands share: the usage-error status, argument types, files of folders, specs or
a located error, and policies by name as usage errors."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

EXIT_INVALID = 2


def json_files(paths: Sequence[str]) -> list[Path]:
    """Expand directories to their ``*.json`` files, sorted; keep files as given."""
    out: list[Path] = []
    for p in map(Path, paths):
        out.extend(sorted(p.glob("*.json")) if p.is_dir() else [p])
    return out


def agent_radius(value: str) -> float:
    r = float(value)
    if not 0 <= r < 1:
        raise argparse.ArgumentTypeError(f"radius must be in [0, 1), got {value}")
    return r


def positive(value: str) -> int:
    n = int(value)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return n


def spec_or_exit(path: str):
    """Load a map or scenario, or print its located error and exit 2."""
    from sim.maps import MapError, load

    try:
        return load(path)
    except MapError as err:
        print(f"error {path}: {err}", file=sys.stderr)
        raise SystemExit(EXIT_INVALID) from None


def scenario_or_exit(path: str):
    """Load a scenario (a map with groups), or print why not and exit 2."""
    from sim.maps import Scenario

    spec = spec_or_exit(path)
    if not isinstance(spec, Scenario):
        print(f"error {path}: a map without groups cannot be simulated (add \"groups\")", file=sys.stderr)
        raise SystemExit(EXIT_INVALID)
    return spec


def policy(name: str):
    """:func:`model.policy_factory` of ``name``; a name that resolves to nothing is a usage error."""
    from model import PolicyError, policy_factory

    try:
        return policy_factory(name)
    except PolicyError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def refused(err) -> int:
    """Print a refusal that names its file or folder (``err.path``, ``err.reason``) and return 2."""
    print(f"error: {err.reason}" if err.path is None else f"error {err.path}: {err.reason}", file=sys.stderr)
    return EXIT_INVALID
