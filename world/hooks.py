"""Finding a world hook (``world.hook``: an installed entry point of group
``swarm_forage.worlds`` or ``module:Class``) and running it for the world core.

The world calls ``Hooked.start`` and ``Hooked.tick`` (world.core, at the points
forage_api.world names); what the hook asks is handed back to the world to apply, and a
hook that raises or asks what cannot be is a ``HookFault``: the world records it and
ends the trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from forage_api import Param
from forage_api.brain import world_of
from forage_api.params import resolve as resolve_params
from forage_api.world import MAX_MEASURES, HookSetup, WorldState
from protocol.plugins import Found, Kind, PluginError
from protocol.scenario import HOOK, Scenario, plugin_overrides
from protocol.seeds import hook_rng
from world.sensing import FAR

HOOKS = Kind("swarm_forage.worlds", "world.hook", "world hook")  # no built-ins


class HookFault(Exception):
    """A world hook that failed at a tick: what the record keeps, and its one line."""

    def __init__(self, name: str, tick: int, cause: str):
        super().__init__(f"world hook {name!r} failed at tick {tick}: {cause}")
        self.name, self.tick, self.cause = name, tick, cause

    def as_row(self) -> dict[str, Any]:
        return {"hook": self.name, "tick": self.tick, "cause": self.cause}


@dataclass(frozen=True)
class Hook(Found):
    @property
    def declared(self) -> tuple[Param, ...]:
        return tuple(getattr(self.cls, "PARAMS", ()))

    def params(self, scenario: Scenario):
        return resolve_params(self.declared, plugin_overrides(scenario.overrides, HOOK), repr(self.name), HOOK)

    def record_fields(self, scenario: Scenario) -> dict[str, Any]:
        return {
            "hook": self.name,
            "hook_dist": self.dist,
            "hook_version": self.version,
            "hook_source": self.source,
            "hook_params": self.params(scenario)._asdict(),
        }


_RESOLVED: dict[str, Hook] = {}


def check(scenario: Scenario) -> Hook | None:
    """The scenario's hook, its parameters checked (None: it has none)."""
    name = scenario.params.world.hook
    given = plugin_overrides(scenario.overrides, HOOK)
    if not name:
        if given:
            raise PluginError(f"{HOOK}.{next(iter(given))}: no world.hook is named to take it")
        return None
    hook = resolve(name)
    hook.params(scenario)
    return hook


def resolve(name: str) -> Hook:
    """The hook a name stands for (imported once per process)."""
    if name not in _RESOLVED:
        found = HOOKS.find(name)
        if not callable(getattr(found.cls, "tick", None)) and not callable(getattr(found.cls, "start", None)):
            raise HOOKS.unknown(name, f"{found.cls.__name__} has neither start(state) nor tick(state)")
        declared = getattr(found.cls, "PARAMS", ())
        if not isinstance(declared, tuple) or not all(isinstance(p, Param) for p in declared):
            raise HOOKS.unknown(name, f"{found.cls.__name__}.PARAMS must be a tuple of forage_api.Param")
        _RESOLVED[name] = Hook(found.name, found.cls, found.dist, found.version, found.root)
    return _RESOLVED[name]


class Hooked:
    """One trial's hook: built from the scenario, called by the world, its asks checked."""

    def __init__(self, scenario: Scenario):
        self.found = check(scenario)
        self.name = self.found.name
        params = self.found.params(scenario)
        try:
            self.hook = self.found.cls(HookSetup(world_of(scenario), hook_rng(scenario), params))
        except Exception as exc:
            raise HookFault(self.name, 0, f"building it failed: {type(exc).__name__}: {exc}") from None
        self.measures: dict[str, float] = {}

    def run(self, what: str, world) -> None:
        """The hook's ``what`` (start or tick) on the world (world.core.World) as it stands,
        and what it asked applied to it, in order."""
        for kind, value in self.call(what, state_of(world)):
            if kind == "end":
                world.ended_by = f"world hook: {value}"
            elif kind == "remove":
                self._remove(world, value)
            else:
                self._add(world, complex(*value))

    def _remove(self, world, slot: int) -> None:
        if not (0 <= slot < len(world.resources)) or not world.in_arena[slot]:
            raise HookFault(self.name, world.tick, f"remove({slot}): no resource out in that slot")
        world.in_arena[slot] = False
        world._sensed[slot] = FAR
        world.free_slots.append(slot)
        world.removed += 1

    def _add(self, world, z: complex) -> None:
        h = world.forage_half
        if abs(z.real) > h or abs(z.imag) > h or (world.obstacles and world.obstacles.inside(np.array([z]))[0]):
            where = f"add({z.real}, {z.imag})"
            raise HookFault(self.name, world.tick, f"{where}: outside the forage range or in an obstacle")
        if world.free_slots:
            k = world.free_slots.pop(0)
        elif world.respawn is not None and world.respawn.slots:
            k = world.respawn.slots.popleft()  # poisson: the hook's arrival takes a free slot
        else:
            world.adds_refused += 1
            return
        world.resources[k] = world._sensed[k] = z
        world.in_arena[k] = True
        world.added += 1

    def call(self, what: str, state: WorldState) -> list[tuple[str, Any]]:
        """The hook's ``what`` (start or tick) on ``state``: what it asked, checked."""
        fn = getattr(self.hook, what, None)
        if fn is None:
            return []
        try:
            fn(state)
        except Exception as exc:
            raise HookFault(self.name, state.tick, f"{what}() raised {type(exc).__name__}: {exc}") from None
        out = []
        for kind, value in state.asked:
            if kind == "measure":
                name, v = value
                if not math.isfinite(v):
                    raise HookFault(self.name, state.tick, f"measure {name!r} is {v}, not a finite number")
                if name not in self.measures and len(self.measures) >= MAX_MEASURES:
                    raise HookFault(self.name, state.tick, f"more than {MAX_MEASURES} measures")
                self.measures[name] = v
            elif kind == "add" and not all(map(math.isfinite, value)):
                raise HookFault(self.name, state.tick, f"add({value[0]}, {value[1]}): not a finite position")
            else:
                out.append((kind, value))
        return out


def state_of(world) -> WorldState:
    """What a hook sees of the world (copies of the truth)."""
    out = np.flatnonzero(world.in_arena)
    return WorldState(
        world.tick,
        world.tick * world.p.world.tick_s,
        np.column_stack([world.z.real, world.z.imag]),
        world.carried.copy(),
        world.alive.copy(),
        tuple(world.states),
        np.column_stack([world.resources[out].real, world.resources[out].imag]),
        out,
        world.delivered,
        len(world.free_slots) + (len(world.respawn.slots) if world.respawn is not None else 0),
    )
