"""What the fault plan may do to a launcher's processes (deploy.faults), through one door.

The fault plan kills and restarts robots, takes the server down and back, and loses a
host (every process it runs, its router too) and regains it; it reads nothing else of
the launcher and writes nothing of it but through these.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable

from deploy.children import Child, Children
from deploy.supervisor import Supervisor


class FaultActions:
    def __init__(self, children: Children, supervisor: Supervisor, restart: Callable[[Child, float], None]):
        self.children = children
        self.supervisor = supervisor
        self.restart = restart  # the launcher's: a new process for the child, its restart counted
        self.lost_for_good = False  # faults.host_down with no return: this host's part is over

    def take_over_server(self) -> None:
        """The schedule brings the server back after its outage, not the supervisor."""
        self.supervisor.supervise_server = False

    def take_over_robots(self, rids) -> None:
        """The schedule's crashed robots: their exits are the plan's, not failures."""
        self.supervisor.robots_injected.update(rids)

    def kill_robot(self, rid: int, sig: int = signal.SIGKILL) -> None:
        self.children.signal(self.children.robots[rid], sig)

    def respawn_robot(self, rid: int) -> None:
        """A new process for robot ``rid`` (its body is taken over, with a new boot id)."""
        child = self.children.robots[rid]
        if self.children.reap(child):  # else still alive: nothing to restart
            self.restart(child, time.monotonic())

    def kill_server(self, sig: int = signal.SIGKILL) -> None:
        self.children.signal(self.children.server, sig)

    def respawn_server(self) -> None:
        if self.children.reap(self.children.server):
            self.restart(self.children.server, time.monotonic())

    def lose_host(self, for_good: bool = False) -> None:
        """This host is lost (faults.host_down): every process it runs, its router too,
        ends by SIGKILL, and nothing is restarted until ``regain_host`` (never, for good)."""
        self.supervisor.host_down = True
        self.lost_for_good = for_good
        for child in (*self.children.robots.values(), self.children.router):
            self.children.signal(child, signal.SIGKILL)

    def regain_host(self) -> None:
        """The lost host is back: its router, then each robot, with new boot ids."""
        self.supervisor.host_down = False
        now = time.monotonic()
        router = self.children.router
        if router is not None and self.children.reap(router):
            self.restart(router, now)
        for child in self.children.robots.values():
            if self.children.reap(child):
                self.restart(child, now)
