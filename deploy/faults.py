"""The fault schedule of a distributed run: real SIGKILLs of robot processes (with or
without restart) and a server outage, at the simulated times of the scenario's
``faults.*`` parameters (the world's telemetry tells the time). Loss and latency
are not here: the seeded link layer in every node does those (protocol/links.py).
"""

from __future__ import annotations

import signal

from deploy.launcher import Launcher
from experiments.engine import crash_set
from protocol.scenario import Scenario


class FaultInjector:
    def __init__(self, launcher: Launcher, scenario: Scenario):
        f = scenario.params.faults
        self.launcher = launcher
        self.crashed = crash_set(scenario)
        self.crash_at = f.crash_at_s if self.crashed else None
        self.restart_at = f.crash_at_s + f.crash_restart_s if self.crashed and \
            f.crash_restart_s >= 0 else None
        self.down = (f.server_down_at_s, f.server_down_at_s + f.server_down_s) \
            if f.server_down_s > 0 else None
        if self.down is not None:
            launcher.supervise_server = False  # the schedule brings it back, not the supervisor
        for rid in self.crashed:
            launcher.robots_injected.add(rid)
        self.log: list[tuple[float, str]] = []

    def step(self, sim_time: float) -> None:
        la = self.launcher
        if self.crash_at is not None and sim_time >= self.crash_at:
            for rid in self.crashed:
                la.kill_robot(rid, signal.SIGKILL)
            self.log.append((sim_time, f"killed robots {self.crashed}"))
            self.crash_at = None
        if self.restart_at is not None and self.crash_at is None and sim_time >= self.restart_at:
            for rid in self.crashed:
                la.respawn_robot(rid)
            self.log.append((sim_time, f"restarted robots {self.crashed}"))
            self.restart_at = None
        if self.down is not None:
            start, end = self.down
            if start is not None and sim_time >= start:
                la.kill_server(signal.SIGKILL)
                self.log.append((sim_time, "killed the server"))
                self.down = (None, end)
            elif start is None and sim_time >= end:
                la.respawn_server()
                self.log.append((sim_time, "restarted the server"))
                self.down = None
