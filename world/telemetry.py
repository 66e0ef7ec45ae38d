"""What observers are told of the world: the telemetry message, the same from the world
process and from the in-process engine's trace (``forage sim --trace``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from protocol.record import tenth_thresholds
from world.core import World

EVENTS_PER_TELEMETRY = 50  # the newest events since the last message (protocol.codec's bound)


class Telemetry:
    """Builds telemetry messages of one world; remembers which tenths it has told."""

    def __init__(self, world: World):
        self.world = world
        self.tenths_sent = 0

    def message(
        self,
        events: list[list[Any]],
        brain_info: Mapping[int, tuple[int, int, float]],
        counters: Mapping[str, Any],
        now: float,
        wall_s: float,
        done: bool = False,
    ) -> dict[str, Any]:
        """The message's fields; ``events`` gains a "tenth" event for each tenth of the
        resources completed since the last message, at its delivery's own tick.
        ``brain_info``: robot -> (trips, queue fill, when last heard, on the clock of ``now``)."""
        w = self.world
        self._tenths(events)
        # whole columns at once: this runs on the world's main thread ten times a second
        poses = np.round(np.column_stack([w.z.real, w.z.imag, w.heading]), 3).tolist()
        robots = []
        for i, ((x, y, h), st, c, a) in enumerate(zip(poses, w.states, w.carried.tolist(), w.alive.tolist())):
            trips, fill, heard = brain_info.get(i, (0, 0, now))
            robots.append([x, y, h, st, c, a, trips, fill, round(now - heard, 2)])
        left, dt = w.resources[w.in_arena], w.p.world.tick_s
        return {
            "tick": w.tick,
            "tick_s": dt,
            "time_s": w.tick * dt,
            "delivered": w.delivered,
            "total": len(w.resources),
            "robots": robots,
            "resources": np.round(np.column_stack([left.real, left.imag]), 3).tolist(),
            "events": events[-EVENTS_PER_TELEMETRY:],
            "counters": dict(counters),
            "done": done,
            "wall_s": wall_s,
        }

    def _tenths(self, events: list[list[Any]]) -> None:
        w = self.world
        ticks, robots = w.tally.delivery_ticks, w.tally.delivery_robots
        marks = tenth_thresholds(len(w.resources))
        while self.tenths_sent < len(marks) and marks[self.tenths_sent] <= len(ticks):
            n = marks[self.tenths_sent]
            events.append([ticks[n - 1], "tenth", robots[n - 1]])
            self.tenths_sent += 1
