"""The launcher's decisions, apart from its processes: exits and time in, starts out.

When the next robot may start (a large swarm starts a few at a time, as the
world sees them come up), what a child's exit means, and which child to restart
when. ``deploy.launcher`` spawns, polls and signals the processes and asks this
what to do; ``tests/machines/test_supervisor.py`` checks the rules directly.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from protocol.process import BRAIN_FAULT_EXIT, MEMORY_EXIT

SERVER = "server"
ROUTER = "router"  # a host's own router, where the world is not


@dataclass(frozen=True)
class Spawn:
    """Start child ``name`` again."""

    name: str


def robot_name(rid: int) -> str:
    return f"robot-{rid}"


def robot_of(name: str) -> int | None:
    return int(name.split("-", 1)[1]) if name.startswith("robot-") else None


class StartGate:
    """Robots start at most ``starting_max`` ahead of those the world has seen come up:
    all of a large swarm at once starves the world and the router, and links lose their
    lease before the clock starts. With none coming up for ``stall_s`` the rest start
    anyway."""

    def __init__(self, starting_max: int, stall_s: float, now: float):
        self.starting_max = starting_max
        self.stall_s = stall_s
        self.up, self.since = 0, now
        self.held = 0  # robots that had to wait for room
        self.stalled = 0  # robots started without room, after the stall

    def must_wait(self, rid: int) -> bool:
        """Whether robot ``rid`` cannot start yet (counted once, when asked first)."""
        wait = rid - self.up >= self.starting_max
        self.held += wait
        return wait

    def ready(self, rid: int, up: int, now: float) -> bool:
        """Whether robot ``rid`` may start now that the world has seen ``up`` robots."""
        if up > self.up:
            self.up, self.since = up, now
        if rid - self.up < self.starting_max:
            return True
        if now - self.since > self.stall_s:
            self.stalled += 1
            return True
        return False


class Supervisor:
    """Which child comes back, and when. A robot that exits is restarted after
    ``delay_s`` when ``restart`` is on, unless the fault schedule killed it; a server that
    exits is restarted after ``delay_s`` unless the fault schedule brings it back."""

    def __init__(self, restart: bool, delay_s: float):
        self.restart = restart
        self.delay_s = delay_s
        self.restart_at: dict[str, float] = {}
        self.restarts: Counter[str] = Counter()
        self.memory_errors: list[int] = []  # robots that ran over their memory cap
        self.events: list[tuple[float, str]] = []
        self.supervise_server = True  # off under a fault schedule
        self.robots_injected: set[int] = set()  # killed by the fault schedule: not restarted
        self.host_down = False  # the fault schedule has this host lost: nothing comes back

    def exited(self, name: str, code: int, now: float) -> None:
        rid = robot_of(name)
        if self.host_down:
            self.events.append((now, f"{name} went with its host"))
            return
        if rid is None:
            self.events.append((now, f"{name} exited"))
            if name == ROUTER:  # it holds nothing of the run: back at once
                self.restart_at[name] = now
            elif self.supervise_server:
                self.restart_at[name] = now + self.delay_s
            return
        if code == BRAIN_FAULT_EXIT:  # the failure policy's: its body stopped for good
            self.events.append((now, f"robot {rid}'s brain failed"))
            return
        if code == MEMORY_EXIT:
            self.memory_errors.append(rid)
            self.events.append((now, f"robot {rid} exceeded its memory cap"))
        else:
            self.events.append((now, f"robot {rid} exited with code {code}"))
        if self.restart and rid not in self.robots_injected:
            self.restart_at[name] = now + self.delay_s

    def due(self, now: float, world_running: bool) -> list[Spawn]:
        """The children whose restart is due (a server only while the world runs)."""
        out = []
        for name, at in sorted(self.restart_at.items()):
            if now >= at and (world_running or name != SERVER):
                del self.restart_at[name]
                out.append(Spawn(name))
        return out

    def spawned(self, name: str, now: float) -> int:
        """A child was started again: its restart count."""
        self.restarts[name] += 1
        rid = robot_of(name)
        self.events.append((now, f"restarted {name}" if rid is None else f"restarted robot {rid}"))
        return self.restarts[name]
