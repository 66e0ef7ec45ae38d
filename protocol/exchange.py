"""The rules of the exchange between the cores, once for both harnesses.

When a request reaches the server and when its reply is due, what a server
outage swallows, which robots crash and when they come back, and the order in
which several robots are served. The in-process engine and the distributed
nodes both call these; ``tests/test_exchange.py`` checks the rules themselves,
and the lockstep-equals-in-process test the whole.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from protocol.scenario import Scenario

T = TypeVar("T")


def arrival_tick(sent_tick: int, delay: int) -> int:
    """The tick a request sent at ``sent_tick`` reaches the server, ``delay`` ticks late."""
    return sent_tick + delay


def reply_due_tick(request_tick: int, delay: int = 0) -> int:
    """A request handled at the end of its tick is answered at the next, ``delay`` late."""
    return request_tick + 1 + delay


def lost_reply_tick(request_tick: int) -> int:
    """When the absence of a lost request's (or reply's) answer is noticed: when it was due."""
    return request_tick + 1


def in_robot_order(items: Iterable[T], robot_id=lambda item: item) -> list[T]:
    """Several robots' messages of one tick are handled in robot-id order, whatever their
    arrival order (lockstep is deterministic by this)."""
    return sorted(items, key=robot_id)


def crash_set(scenario: Scenario) -> list[int]:
    """Which robots crash: drawn from the seed alone, the same in both harnesses."""
    k = min(scenario.params.faults.crash_robots, scenario.robots)
    if k == 0:
        return []
    rng = np.random.default_rng([scenario.seed, 0xC4A5])
    return sorted(int(i) for i in rng.choice(scenario.robots, size=k, replace=False))


@dataclass(frozen=True)
class FaultSchedule:
    """The fault plan in ticks: which robots crash at which tick and come back at which
    (None: never), and the ticks the server is down, [down_from, down_until)."""

    crashed: tuple[int, ...]
    crash_tick: int | None
    restart_tick: int | None
    down_from: int | None
    down_until: int | None

    @classmethod
    def of(cls, scenario: Scenario) -> FaultSchedule:
        f, dt = scenario.params.faults, scenario.params.world.tick_s
        crashed = tuple(crash_set(scenario))
        crash = round(f.crash_at_s / dt) if crashed else None
        restart = crash + round(f.crash_restart_s / dt) if crashed and f.crash_restart_s >= 0 else None
        down = f.server_down_s > 0
        return cls(
            crashed,
            crash,
            restart,
            round(f.server_down_at_s / dt) if down else None,
            round((f.server_down_at_s + f.server_down_s) / dt) if down else None,
        )

    def server_down(self, tick: int) -> bool:
        """Whether a request reaching the server at ``tick`` is swallowed by an outage."""
        return self.down_from is not None and self.down_from <= tick < self.down_until
