"""The fault schedule of a distributed run: real SIGKILLs of robot processes (with or
without restart) and a server outage, at the simulated times of the scenario's
``faults.*`` parameters (the world's telemetry tells the time). Loss and latency
are not here: the seeded link layer in every node does those (protocol/links.py).
"""

from __future__ import annotations

import shutil
import signal
import subprocess

from deploy.launcher import Launcher
from protocol.exchange import FaultSchedule
from protocol.scenario import Scenario


class FaultInjector:
    """The fault plan's crashes, restarts and server outage (protocol.exchange's schedule),
    as real SIGKILLs and restarts once the world's clock has reached their ticks."""

    def __init__(self, launcher: Launcher, scenario: Scenario):
        self.launcher = launcher
        self.dt = scenario.params.world.tick_s
        s = self.schedule = FaultSchedule.of(scenario)
        here = set(launcher.robot_ids)  # one host of several acts on its own processes only
        self.crashed = [rid for rid in s.crashed if rid in here]
        self.crash_at, self.restart_at = s.crash_tick, s.restart_tick
        self.down = (s.down_from, s.down_until) if s.down_from is not None and "server" in launcher.roles else None
        if self.down is not None:
            launcher.supervise_server = False  # the schedule brings it back, not the supervisor
        for rid in self.crashed:
            launcher.robots_injected.add(rid)
        self.log: list[tuple[float, str]] = []

    def step(self, sim_time: float) -> None:
        tick = sim_time / self.dt
        self._crashes(sim_time, tick)
        if self.down is not None:
            self._outage(sim_time, tick)

    def _crashes(self, sim_time: float, tick: float) -> None:
        la = self.launcher
        if self.crash_at is not None and tick >= self.crash_at:
            for rid in self.crashed:
                la.kill_robot(rid, signal.SIGKILL)
            self.log.append((sim_time, f"killed robots {self.crashed}"))
            self.crash_at = None
        if self.restart_at is not None and self.crash_at is None and tick >= self.restart_at:
            for rid in self.crashed:
                la.respawn_robot(rid)
            self.log.append((sim_time, f"restarted robots {self.crashed}"))
            self.restart_at = None

    def _outage(self, sim_time: float, tick: float) -> None:
        start, end = self.down
        if start is not None and tick >= start:
            self.launcher.kill_server(signal.SIGKILL)
            self.log.append((sim_time, "killed the server"))
            self.down = (None, end)
        elif start is None and tick >= end:
            self.launcher.respawn_server()
            self.log.append((sim_time, "restarted the server"))
            self.down = None


class NetworkFaults:
    """Partitions (the robots' link down, then up) and real packet loss (nftables' random
    drop) on a network-namespace deployment. Where they cannot act they say why, once."""

    TABLE = "forage"

    def __init__(self, launcher: Launcher, scenario: Scenario):
        f = scenario.params.faults
        self.launcher = launcher
        self.skipped: list[str] = []
        self.partition = (f.partition_at_s, f.partition_at_s + f.partition_s) if f.partition_s > 0 else None
        self.loss = f.nft_loss
        dep = launcher.deployment
        host = dep.host_of("robots") if dep is not None else None
        self.ns = host.netns if host is not None else None
        self.dev = host.link if host is not None else None
        wanted = self.partition is not None or self.loss > 0
        if wanted and (self.ns is None or self.dev is None):
            self.skipped.append(
                "partitions and nft loss need a network-namespace deployment "
                "whose robots' host names its link (forage up --deploy)"
            )
            self.partition, self.loss = None, 0.0
        elif self.loss > 0 and shutil.which("nft") is None:
            self.skipped.append("nft loss needs nftables (apt-get install nftables)")
            self.loss = 0.0
        self.installed = False

    def _run(self, *cmd: str) -> bool:
        done = subprocess.run(["ip", "netns", "exec", self.ns, *cmd], capture_output=True, text=True, timeout=10)
        if done.returncode != 0:
            self.skipped.append(f"{' '.join(cmd)}: {done.stderr.strip()}")
        return done.returncode == 0

    def start(self) -> None:
        if self.loss > 0 and not self.installed:
            per_mille = round(self.loss * 1000)
            self.installed = (
                self._run("nft", "add", "table", "inet", self.TABLE)
                and self._run(
                    "nft",
                    "add",
                    "chain",
                    "inet",
                    self.TABLE,
                    "in",
                    "{ type filter hook input priority 0; policy accept; }",
                )
                and self._run(
                    "nft",
                    "add",
                    "rule",
                    "inet",
                    self.TABLE,
                    "in",
                    "numgen",
                    "random",
                    "mod",
                    "1000",
                    "<",
                    str(per_mille),
                    "drop",
                )
            )

    def step(self, sim_time: float) -> None:
        if self.partition is None:
            return
        start, end = self.partition
        if start is not None and sim_time >= start:
            self._run("ip", "link", "set", self.dev, "down")
            self.partition = (None, end)
        elif start is None and sim_time >= end:
            self._run("ip", "link", "set", self.dev, "up")
            self.partition = None

    def stop(self) -> None:
        if self.partition is not None and self.partition[0] is None:
            self._run("ip", "link", "set", self.dev, "up")
        if self.installed:
            self._run("nft", "delete", "table", "inet", self.TABLE)
            self.installed = False


class Faults:
    """Every scheduled fault of a distributed run, on the world's simulated clock (read from
    the progress file the world keeps in the run directory)."""

    def __init__(self, launcher: Launcher):
        self.launcher = launcher
        self.processes = FaultInjector(launcher, launcher.scenario)
        self.network = NetworkFaults(launcher, launcher.scenario)
        self.started = False

    @property
    def log(self):
        return self.processes.log

    def step(self) -> None:
        t = self.launcher.sim_time()
        if t is None:
            return
        if not self.started:
            self.network.start()
            self.started = True
        self.processes.step(t)
        self.network.step(t)

    def stop(self) -> None:
        self.network.stop()
