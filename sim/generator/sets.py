"""Scenario sets: one family's run of scenarios, the manifest of every shipped set, and writing a set to disk.

Scenario ``i`` of family ``F`` in a set of seed ``S`` is seeded by
``SeedSequence([S, crc32(F), i])``: a pure function of ``(S, F, i)`` and the ranges of its
part, the same in every process. It is named ``f"{prefix}-{i:03d}-{F}"``, so that a sorted
folder interleaves the families (its first few files span them). ``roads_v1`` keeps v1's
seeding (``SeedSequence([S, i])``) and names (``f"{prefix}-{i:03d}"``), and its files gain
``"family": "roads_v1"``.

The manifest (``scenarios/sets.json``) lists the v2 families once and, per set, its name
(the folder beside the manifest), seed and *parts*: ``count`` scenarios of a size range, a
density range and crowd bounds. A part names a ``family``, or none: then its count is dealt
round-robin over the manifest's families, so a new family is one line in the manifest and
the sets keep their sizes. A set may be kept ``apart_from`` others: a scenario whose map
(size and obstacles) is one of theirs is drawn again from ``SeedSequence([S, crc32(F), i, k])``,
``k = 1, 2, ...``; small maps of a simple family coincide by chance otherwise.
"""

from __future__ import annotations

import json
import os
import zlib
from collections.abc import Collection, Sequence
from pathlib import Path

import numpy as np
import pydantic
from pydantic import BaseModel, ConfigDict, Field

from sim.generator.compose import ScenarioConfig, generate_scenario
from sim.generator.families import FAMILIES
from sim.generator.roads_v1 import GeneratorConfig
from sim.generator.roads_v1 import generate_scenario as generate_v1
from sim.maps import dumps, parse_scenario, save

V1 = "roads_v1"
_STRICT = ConfigDict(extra="forbid", frozen=True)


class Part(BaseModel):
    """``count`` scenarios of one family (or of every manifest family, dealt round-robin)."""

    model_config = _STRICT
    count: int = Field(ge=1)
    family: str | None = None
    sizes: tuple[int, int] = (12, 32)
    densities: tuple[float, float] | None = None
    agents: tuple[int, int] | None = None


class SetSpec(BaseModel):
    """One set: its folder name beside the manifest, seed, name prefix (default: the name, ``_`` -> ``-``) and parts."""

    model_config = _STRICT
    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    seed: int = Field(ge=0)
    prefix: str | None = None
    apart_from: tuple[str, ...] = ()
    parts: tuple[Part, ...] = Field(min_length=1)

    @property
    def label(self) -> str:
        return self.prefix or self.name.replace("_", "-")


class Manifest(BaseModel):
    """Every shipped set. ``families``: the v2 families a part without ``family`` is dealt over."""

    model_config = _STRICT
    version: int = Field(1, ge=1, le=1)
    families: tuple[str, ...] = Field(min_length=1)
    sets: tuple[SetSpec, ...]

    def named(self, name: str) -> SetSpec:
        for spec in self.sets:
            if spec.name == name:
                return spec
        raise KeyError(f"no set {name!r} in the manifest; it has {[s.name for s in self.sets]}")


DEFAULT_DENSITIES = (0.1, 0.3)
DEFAULT_AGENTS = (20, 240)
MAX_REDRAWS = 100


def load_manifest(path: str | os.PathLike) -> Manifest:
    """Read and check a manifest: unknown keys, families and duplicate set names are errors naming the place.

    Raises:
        ValueError: with the file and the first problems.
    """
    try:
        manifest = Manifest.model_validate(json.loads(Path(path).read_text(encoding="utf-8")))
    except (OSError, json.JSONDecodeError, pydantic.ValidationError) as err:
        raise ValueError(f"{path}: {err}") from None
    known = set(FAMILIES) | {V1}
    problems = [f"families: unknown family {f!r}" for f in manifest.families if f not in FAMILIES]
    for spec in manifest.sets:
        for k, part in enumerate(spec.parts):
            where = f"sets[{spec.name}].parts[{k}]"
            if part.family is not None and part.family not in known:
                problems.append(f"{where}: unknown family {part.family!r}; known: {sorted(known)}")
            if part.family == V1 and (part.densities or part.agents):
                problems.append(f"{where}: {V1} has a fixed crowd of 40; no densities or agents")
    names = [s.name for s in manifest.sets]
    problems += [f"sets: {n!r} appears twice" for n in sorted({n for n in names if names.count(n) > 1})]
    problems += [f"sets[{spec.name}].apart_from: no set {other!r}" for spec in manifest.sets
                 for other in spec.apart_from if other not in names]
    if problems:
        raise ValueError(f"{path}: " + "; ".join(problems))
    return manifest


def deal(part: Part, families: Sequence[str], turn: int = 0) -> list[tuple[str, int]]:
    """The part's (family, count) shares: its own family, or its count dealt round-robin over ``families``.

    The remainder goes to the families from position ``turn`` on (the part's index in its
    set), so that remainders do not always favour the first family.
    """
    if part.family is not None:
        return [(part.family, part.count)]
    n = len(families)
    shares = [(f, part.count // n + ((k - turn) % n < part.count % n)) for k, f in enumerate(families)]
    return [(f, c) for f, c in shares if c]


def map_key(scenario: dict) -> tuple:
    """What makes two scenarios the same map: the size and the set of obstacles."""
    return scenario["width"], scenario["height"], tuple(sorted(tuple(r) for r in scenario["obstacles"]))


def build_sets(manifest: Manifest, names: Sequence[str]) -> dict[str, list[dict]]:
    """The named sets of a manifest, with the sets they are kept apart from built first (not returned).

    Raises:
        ValueError: ``apart_from`` goes round in a circle.
    """
    built: dict[str, list[dict]] = {}

    def visit(name: str, trail: tuple[str, ...]) -> list[dict]:
        if name in trail:
            raise ValueError(f"apart_from goes round in a circle: {' -> '.join((*trail, name))}")
        if name not in built:
            spec = manifest.named(name)
            avoid = {map_key(s) for other in spec.apart_from for s in visit(other, (*trail, name))}
            built[name] = build_set(spec, manifest.families, avoid)
        return built[name]

    return {name: visit(name, ()) for name in names}


def build_set(spec: SetSpec, families: Sequence[str], avoid: Collection[tuple] = frozenset()) -> list[dict]:
    """Every scenario of a manifest set, in part order; a family's index runs on across parts.

    Args:
        spec: the set.
        families: the manifest's families.
        avoid: ``map_key``s of the sets it is kept apart from.
    Returns:
        scenario dicts (DESIGN §3 plus ``"family"``).
    """
    next_index: dict[str, int] = {}
    out: list[dict] = []
    for turn, part in enumerate(spec.parts):
        for family, count in deal(part, families, turn):
            start = next_index.get(family, 0)
            out += generate(family, spec.seed, count, spec.label, sizes=part.sizes, densities=part.densities,
                            agents=part.agents, start=start, avoid=avoid)
            next_index[family] = start + count
    return out


def generate(family: str, seed: int, count: int, prefix: str, *, sizes: tuple[int, int] | None = None,
             densities: tuple[float, float] | None = None, agents: tuple[int, int] | None = None,
             start: int = 0, avoid: Collection[tuple] = frozenset(),
             config: ScenarioConfig = ScenarioConfig()) -> list[dict]:
    """Scenarios ``start .. start + count - 1`` of one family.

    Args:
        family: a registered v2 family, or ``"roads_v1"``.
        seed: non-negative seed of the set.
        count: number of scenarios.
        prefix: name prefix.
        sizes: range of the map's sides (even; default 12..32).
        densities: range of agents per free block (v2; default 0.1..0.3).
        agents: bounds of the crowd (v2; default 20..240).
        start: index of the first scenario.
        avoid: ``map_key``s a scenario must not have (redrawn until it has not).
        config: v2 settings.
    Returns:
        scenario dicts with ``"family"``.
    """
    if seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    lo, hi = sizes or (12, 32)
    if lo % 2 or hi % 2 or not 2 <= lo <= hi:
        raise ValueError(f"sizes must be even with 2 <= min <= max, got {lo}..{hi}")
    if densities is not None and not 0 < densities[0] <= densities[1]:
        raise ValueError(f"densities must be positive with min <= max, got {densities}")
    if agents is not None and not 1 <= agents[0] <= agents[1]:
        raise ValueError(f"agents must be at least 1 with min <= max, got {agents}")
    if family == V1:
        if densities is not None or agents is not None:
            raise ValueError(f"{V1} has a fixed crowd of 40: no densities or agents")
        v1 = GeneratorConfig(min_size=lo, max_size=hi)

        def draw(rng: np.random.Generator, i: int) -> dict:
            return {**generate_v1(rng, f"{prefix}-{i:03d}", v1), "family": V1}
        entropy: list[int] = [seed]
    elif family in FAMILIES:
        def draw(rng: np.random.Generator, i: int) -> dict:
            return generate_scenario(rng, family, FAMILIES[family], f"{prefix}-{i:03d}-{family}", sizes=(lo, hi),
                                     densities=densities or DEFAULT_DENSITIES, agents=agents or DEFAULT_AGENTS,
                                     config=config)
        entropy = [seed, zlib.crc32(family.encode())]
    else:
        raise ValueError(f"unknown family {family!r}; known: {sorted([*FAMILIES, V1])}")
    out = []
    for i in range(start, start + count):
        for k in range(MAX_REDRAWS):
            scenario = draw(np.random.default_rng(np.random.SeedSequence([*entropy, i] + ([k] if k else []))), i)
            if map_key(scenario) not in avoid:
                break
        else:
            raise RuntimeError(f"{family} scenario {i}: every one of {MAX_REDRAWS} draws is a map to avoid")
        out.append(scenario)
    return out


class SetClash(ValueError):
    """Writing a set would overwrite (or, pruning, delete) files with other content."""

    def __init__(self, paths: list[Path]):
        self.paths = paths
        super().__init__(f"{paths[0]}: exists with other content ({len(paths)} such files); pass --force to overwrite")


def write_set(folder: str | os.PathLike, scenarios: list[dict], *, force: bool = False, prune: bool = False) -> int:
    """Validate and write scenarios as ``folder/<name>.json`` (canonical form, atomically).

    Args:
        folder: the set's folder (created).
        scenarios: scenario dicts.
        force: overwrite files with other content (and delete stale ones when pruning).
        prune: the folder holds exactly this set: other ``*.json`` files in it are stale.
    Returns:
        number of files written.
    Raises:
        SetClash: a file differs (or is stale), without ``force``; nothing is written then.
    """
    out = Path(folder)
    specs = [parse_scenario(d) for d in scenarios]
    targets = {out / f"{s.name}.json": s for s in specs}
    clash = [t for t, s in targets.items() if t.exists() and t.read_text(encoding="utf-8") != dumps(s)]
    stale = sorted(p for p in out.glob("*.json") if p not in targets) if prune and out.is_dir() else []
    if (clash or stale) and not force:
        raise SetClash(clash + stale)
    out.mkdir(parents=True, exist_ok=True)
    for path in stale:
        path.unlink()
    for target, spec in targets.items():
        save(spec, target)
    return len(targets)
