"""Sweep files: a base scenario, axes to vary and a number of seeds, run as independent trials.

Seeds derive from the sweep's base seed and a trial's coordinates *other than
the algorithm*, so every algorithm faces the same layouts (paired
comparisons) and a trial gives the same row wherever it runs. Rows go to one
Parquet file, rewritten atomically as results come in; a rerun skips every
trial whose key (scenario hash + seed) and coordinates are already there.

A ``variant`` axis names sets of coordinates from the file's ``[variants]``
table (e.g. an algorithm with some of its parameters), for comparisons that are
not a grid, such as ablations; variants are always paired.

``layouts`` names a Parquet file of runs that recorded the layout they were given
(``placed_layout``: ARGoS runs whose resources CPFA-ARGoS's generator placed,
scripts/argos/run.py): each trial replays the layout of the run with its distribution and
seed (``world.layout``), so the two are paired on the same resources.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from central_server import strategies
from protocol.scenario import (
    SCENARIO_FIELDS,
    Scenario,
    ScenarioError,
    read_toml,
    scenario_from_mapping,
)
from robot_agent.registry import check, typed
from world import hooks

SWEEP_KEYS = {
    "name": str,
    "seeds": int,
    "base_seed": int,
    "paired": list,
    "base": dict,
    "axes": dict,
    "variants": dict,
    "layouts": str,
}


@dataclass(frozen=True)
class Trial:
    coords: tuple[tuple[str, Any], ...]  # axis name -> value, in axis order
    index: int  # seed index 0 .. seeds-1
    scenario: Scenario
    rank: int = 0  # the variant's place on its axis (reports keep the file's order)

    @property
    def key(self) -> str:
        return f"{self.scenario.hash()}:{self.scenario.seed}"


@dataclass(frozen=True)
class Sweep:
    name: str
    base: Scenario
    axes: tuple[tuple[str, tuple[Any, ...]], ...]
    seeds: int
    base_seed: int
    paired: tuple[str, ...] = ("algorithm",)  # axes left out of the seed: same layouts
    variants: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()  # name -> coordinates
    layouts: tuple[tuple[tuple[str, int], str], ...] = ()  # (distribution, seed) -> world.layout

    def trials(self) -> list[Trial]:
        names = [a for a, _ in self.axes]
        out = []
        # seed by seed: a sweep stopped half way holds complete, paired sets of seeds
        for index in range(self.seeds):
            for values in itertools.product(*(v for _, v in self.axes)):
                coords = tuple(zip(names, values))
                seed = derive_seed(self.base_seed, coords, index, self.paired + ("variant",))
                scenario = self.replayed(apply_coords(self.base, self.expand(coords), seed))
                rank = dict(self.axes)["variant"].index(dict(coords)["variant"]) if "variant" in names else 0
                out.append(Trial(coords, index, scenario, rank))
        return out

    def replayed(self, scenario: Scenario) -> Scenario:
        """The scenario with the layout it replays, when the sweep has ``layouts``."""
        if not self.layouts:
            return scenario
        text = dict(self.layouts).get((scenario.distribution, scenario.seed))
        if text is None:
            raise ScenarioError(f"layouts: no {scenario.distribution} layout for seed {scenario.seed}")
        return scenario.with_overrides(**{"world.layout": text})

    def expand(self, coords):
        """The coordinates with a variant replaced by what it names."""
        named = dict(self.variants)
        out = []
        for k, v in coords:
            out += list(named[v]) if k == "variant" else [(k, v)]
        return tuple(out)


def derive_seed(base_seed: int, coords, index: int, paired=("algorithm",)) -> int:
    """A 63-bit seed from the base seed, the coordinates but the paired ones (by default the
    algorithm) and the seed index."""
    rest = sorted((k, v) for k, v in coords if k not in paired)
    blob = json.dumps([base_seed, rest, index], sort_keys=True, default=str).encode()
    return int.from_bytes(hashlib.sha256(blob).digest()[:8], "big") >> 1


def apply_coords(base: Scenario, coords, seed: int) -> Scenario:
    fields = {k: v for k, v in coords if k in SCENARIO_FIELDS}
    params = {k: v for k, v in coords if k not in SCENARIO_FIELDS}
    if "arena_m" in fields:
        fields["arena_m"] = float(fields["arena_m"])
    scenario = base.replace(**fields, seed=seed, overrides=tuple({**dict(base.overrides), **params}.items()))
    return strategies.typed(typed(scenario))


# a sweep file's top-level keys and the TOML type each must have
def load_sweep(path: str | Path) -> Sweep:
    """A sweep file, every key and every trial's scenario checked: any error is one
    ScenarioError naming the file and the key, before any trial runs."""
    data = read_toml(path, "sweep file")
    try:
        return _sweep(data, Path(path).stem, Path(path).parent)
    except ScenarioError as exc:
        raise ScenarioError(f"sweep file {path}: {exc}") from None


def _sweep(data: dict, stem: str, here: Path = Path(".")) -> Sweep:
    _check_keys(data)
    axes = _axes(data)
    seeds = data.get("seeds", 30)
    if seeds < 1:
        raise ScenarioError(f"seeds: expected a positive whole number, got {seeds!r}")
    if data.get("base_seed", 0) < 0:
        raise ScenarioError(f"base_seed: expected a whole number >= 0, got {data['base_seed']!r}")
    paired = tuple(data.get("paired", ["algorithm"]))
    unknown = [a for a in paired if a not in dict(axes) and a != "algorithm"]
    if unknown:
        raise ScenarioError(f"paired: {unknown[0]} is not an axis of this sweep")
    sweep = Sweep(
        name=data.get("name", stem),
        base=scenario_from_mapping(data.get("base", {})),
        axes=axes,
        seeds=seeds,
        base_seed=data.get("base_seed", 0),
        paired=paired,
        variants=_variants(data, axes),
        layouts=_layouts(here / data["layouts"]) if "layouts" in data else (),
    )
    _check_trials(sweep)
    if sweep.layouts:
        sweep.trials()  # every trial has its layout
    return sweep


def _layouts(path: Path) -> tuple:
    """``layouts``: each recorded ``placed_layout`` by (distribution, seed)."""
    if not path.exists():
        raise ScenarioError(f"layouts: {path} not found")
    frame = pd.read_parquet(path)
    if "placed_layout" not in frame:
        raise ScenarioError(f"layouts: {path} has no placed_layout column (no run in it placed its own layout)")
    rows = frame.dropna(subset=["placed_layout"])
    keys = zip(rows["distribution"].astype(str), rows["seed"].astype(int))
    found: dict[tuple[str, int], str] = {}
    for key, text in zip(keys, rows["placed_layout"]):
        if found.setdefault(key, str(text)) != text:
            raise ScenarioError(f"layouts: {path} holds two layouts for the {key[0]} seed {key[1]}")
    return tuple(found.items())


def _check_keys(data: dict) -> None:
    for key, value in data.items():
        kind = SWEEP_KEYS.get(key)
        if kind is None:
            raise ScenarioError(f"{key}: unknown key (known: {', '.join(sorted(SWEEP_KEYS))})")
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            what = {str: "text", int: "a whole number", list: "a list", dict: "a table"}[kind]
            raise ScenarioError(f"{key}: expected {what}, got {value!r}")


def _axes(data: dict) -> tuple:
    axes = []
    for name, values in data.get("axes", {}).items():
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"axes.{name}: expected a non-empty list of values")
        axes.append((name, tuple(values)))
    return tuple(axes)


def _variants(data: dict, axes: tuple) -> tuple:
    variants = []
    for name, coords in data.get("variants", {}).items():
        if not isinstance(coords, dict):
            raise ScenarioError(f"variants.{name}: expected a table of coordinates")
        variants.append((name, tuple(coords.items())))
    for v in dict(axes).get("variant", ()):
        if v not in dict(variants):
            raise ScenarioError(f"axes.variant: {v!r} is not defined under [variants]")
    return tuple(variants)


def _check_trials(sweep: Sweep) -> None:
    """Every coordinate combination's scenario and controller, before any trial runs."""
    for values in itertools.product(*(v for _, v in sweep.axes)):
        coords = sweep.expand(tuple(zip([a for a, _ in sweep.axes], values)))
        try:
            scenario = apply_coords(sweep.base, coords, 0)
            check(scenario)
            strategies.check(scenario)
            hooks.check(scenario)
        except ScenarioError as exc:
            where = ", ".join(f"{k} = {v!r}" for k, v in coords)
            raise ScenarioError(f"{exc} (the trials with {where})" if where else str(exc)) from None
