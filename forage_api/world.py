"""World hooks, the loop functions of this project: a plugin that sees the world at each
tick and may change its resources, end the trial and record measures of its own.

A hook is a class built from one ``HookSetup``; the world calls ``start(state)`` once,
at time 0 after the resources are placed, and ``tick(state)`` once every tick, after the
bodies have moved, the deliveries are in and any respawned resources are back, and
before the brains due this tick are woken, so that they see what the hook did. It runs
in the world's own process (``forage up``) and in the engine (``forage sim``, sweeps)
alike, at that one point, and draws only from its own stream (``HookSetup.rng``), so a
lockstep run still gives the in-process record. What it asks of ``state`` (``add``,
``remove``, ``end``, ``measure``) takes effect when its call returns, in the order asked.
A hook that raises ends the trial, and the record and the command line say so in one
line, as for a failing brain.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from forage_api.brain import World

MAX_MEASURES = 32  # distinct measure names a hook may record
MAX_NAME = 32  # characters of a measure's name


class HookSetup(NamedTuple):
    """What a world hook is built from (its one constructor argument)."""

    world: World  # the arena, the nest, the clock and the bodies' abilities (forage_api.World)
    rng: np.random.Generator  # the hook's own seeded stream: every random choice draws from it
    params: Any  # the hook's PARAMS as a named tuple of their values (``hook.<name>`` in a scenario)


class WorldState:
    """The world as a hook sees it at one tick (read-only arrays, copies of the truth),
    and what it may ask of it."""

    def __init__(
        self,
        tick: int,
        time_s: float,
        robots: np.ndarray,
        carrying: np.ndarray,
        alive: np.ndarray,
        states: tuple[str, ...],
        resources: np.ndarray,
        slots: np.ndarray,
        delivered: int,
        free: int,
    ):
        self.tick = tick  # the tick just stepped (0 at start)
        self.time_s = time_s  # simulated seconds
        self.robots = robots  # (robots, 2): each body's x, y, metres from the nest's centre
        self.carrying = carrying  # (robots,) bool: the body holds a resource
        self.alive = alive  # (robots,) bool: its brain runs
        self.states = states  # each brain's last reported state
        self.resources = resources  # (k, 2): the resources out in the arena, x and y
        self.slots = slots  # (k,) int: each one's slot, what ``remove`` takes
        self.delivered = delivered  # deliveries so far
        self.free = free  # slots ``add`` may fill now (the world holds at most ``resources``)
        self.asked: list[tuple[str, Any]] = []

    def add(self, x: float, y: float) -> None:
        """A new resource at (x, y), in a free slot (none free: not added, and counted)."""
        self.asked.append(("add", (float(x), float(y))))

    def remove(self, slot: int) -> None:
        """The resource in ``slot`` (one of ``slots``) leaves the arena; its slot is free."""
        self.asked.append(("remove", int(slot)))

    def end(self, reason: str) -> None:
        """The trial ends with this tick; ``reason`` goes into the record (``ended_by``)."""
        self.asked.append(("end", str(reason)[:200]))

    def measure(self, name: str, value: float) -> None:
        """A measure of the hook's own: its latest value goes into each sample of the
        trial's time series (``hook.<name>``, with ``world.sample_s``) and into the record."""
        self.asked.append(("measure", (str(name)[:MAX_NAME], float(value))))


@runtime_checkable
class WorldHook(Protocol):
    """A world hook: ``start`` once at time 0, ``tick`` at every tick (either may be absent)."""

    def tick(self, state: WorldState) -> None: ...
