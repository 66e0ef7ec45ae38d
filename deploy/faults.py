"""The fault schedule of a distributed run: real SIGKILLs of robot processes (with or
without restart), a server outage, a lost host and a partition, at the simulated times
of the scenario's ``faults.*`` parameters (the world's progress file, or on another
host its telemetry, tells the time). Loss and latency are not here: the seeded link
layer in every node does those (protocol/links.py).
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import time

from deploy.launcher import Launcher
from protocol.exchange import FaultSchedule
from protocol.scenario import Scenario
from protocol.timing import Clock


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
            launcher.fault_actions.take_over_server()
        launcher.fault_actions.take_over_robots(self.crashed)
        self.log: list[tuple[float, str]] = []

    def step(self, sim_time: float) -> None:
        tick = sim_time / self.dt
        self._crashes(sim_time, tick)
        if self.down is not None:
            self._outage(sim_time, tick)

    def _crashes(self, sim_time: float, tick: float) -> None:
        la = self.launcher.fault_actions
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
            self.launcher.fault_actions.kill_server(signal.SIGKILL)
            self.log.append((sim_time, "killed the server"))
            self.down = (None, end)
        elif start is None and tick >= end:
            self.launcher.fault_actions.respawn_server()
            self.log.append((sim_time, "restarted the server"))
            self.down = None


def wall_s(launcher: Launcher, sim_s: float, what: str, skipped: list[str]) -> float | None:
    """A host cut off from the world cannot read its clock: it times ``sim_s`` simulated
    seconds on its own, at the paced clock's speed. Lockstep has no rate to time it by."""
    if launcher.clock != Clock.PACED:
        skipped.append(f"{what} on a host of several needs the paced clock (lockstep's rate is unknown)")
        return None
    return sim_s / launcher.speed


class HostDown:
    """``faults.host_down``, by the named host's own agent: at ``host_down_at_s`` every
    process of the host, its router too, ends by SIGKILL (the world sees its robots die);
    ``host_down_s`` later they all start again, the robots with new boot ids."""

    def __init__(self, launcher: Launcher, scenario: Scenario):
        f = scenario.params.faults
        self.launcher = launcher
        self.skipped: list[str] = []
        here = launcher.plan is not None and f.host_down == launcher.host_name
        if f.host_down and launcher.plan is None:
            self.skipped.append("faults.host_down needs a deployment of several hosts (forage host)")
        self.at = f.host_down_at_s if here else None
        self.down_for = None
        if here and f.host_down_s > 0:
            self.down_for = wall_s(launcher, f.host_down_s, "faults.host_down", self.skipped)
            if self.down_for is None:
                self.at = None
        self.back_at: float | None = None
        self.log: list[tuple[float, str]] = []

    def step(self, sim_time: float) -> None:
        if self.at is not None and sim_time >= self.at:
            self.launcher.fault_actions.lose_host(for_good=self.down_for is None)
            self.log.append((sim_time, f"host {self.launcher.host_name} lost"))
            self.at = None
            if self.down_for is not None:
                self.back_at = time.monotonic() + self.down_for
        elif self.back_at is not None and time.monotonic() >= self.back_at:
            self.launcher.fault_actions.regain_host()
            self.log.append((sim_time, f"host {self.launcher.host_name} back"))
            self.back_at = None


class NetworkFaults:
    """Partitions (a host's link down, then up) and real packet loss (nftables' random
    drop) on a network-namespace deployment. Where they cannot act they say why, once.

    One launcher over namespaces (the direct topology) acts on the robots' host through
    ``ip netns exec``, on the world's clock. On several hosts, each agent acts in its
    own namespace: a partition by the host ``faults.partition_host`` names (empty: the
    one robots' host), timed on its own while it is cut off; the loss on every host
    that runs robots."""

    TABLE = "forage"

    def __init__(self, launcher: Launcher, scenario: Scenario):
        f = scenario.params.faults
        self.launcher = launcher
        self.skipped: list[str] = []
        self.partition = (f.partition_at_s, f.partition_at_s + f.partition_s) if f.partition_s > 0 else None
        self.loss = f.nft_loss
        self.heal_after: float | None = None  # several hosts: wall seconds the cut lasts
        self.log: list[tuple[float, str]] = []
        self.cut_at: float | None = None
        if launcher.plan is not None:
            self._as_one_host_of_several(scenario)
        else:
            self._as_one_launcher(scenario)
        if self.loss > 0 and shutil.which("nft") is None:
            self.skipped.append("nft loss needs nftables (apt-get install nftables)")
            self.loss = 0.0
        self.installed = False

    def _as_one_launcher(self, scenario: Scenario) -> None:
        f, dep = scenario.params.faults, self.launcher.deployment
        host = dep.host_of("robots") if dep is not None else None
        self.prefix = ["ip", "netns", "exec", host.netns] if host is not None and host.netns else None
        self.dev = host.link if host is not None else None
        if f.partition_host and host is not None and f.partition_host != host.name:
            self.skipped.append(f"faults.partition_host: only the robots' host {host.name!r} can be cut here")
            self.partition = None
        if (self.partition is not None or self.loss > 0) and (self.prefix is None or self.dev is None):
            self.skipped.append(
                "partitions and nft loss need a network-namespace deployment "
                "whose robots' host names its link (forage up --deploy)"
            )
            self.partition, self.loss = None, 0.0

    def _as_one_host_of_several(self, scenario: Scenario) -> None:
        f, plan = scenario.params.faults, self.launcher.plan
        self.prefix, self.dev = [], plan.link  # this agent runs in its host's own namespace
        if not plan.cut_off:
            self.partition = None
        if not plan.robot_ids:
            self.loss = 0.0
        if (self.partition is not None or self.loss > 0) and self.dev is None:
            self.skipped.append(f"host {plan.name}: partitions and nft loss need its link in the deployment file")
            self.partition, self.loss = None, 0.0
        if self.partition is not None:
            self.heal_after = wall_s(self.launcher, f.partition_s, "faults.partition_s", self.skipped)
            if self.heal_after is None:
                self.partition = None

    def _run(self, *cmd: str) -> bool:
        done = subprocess.run([*self.prefix, *cmd], capture_output=True, text=True, timeout=10)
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
            self.cut_at = time.monotonic()
            self.log.append((sim_time, f"link {self.dev} down"))
        elif start is None and self._healed(sim_time, end):
            self._run("ip", "link", "set", self.dev, "up")
            self.partition = None
            self.log.append((sim_time, f"link {self.dev} up"))

    def _healed(self, sim_time: float, end: float) -> bool:
        if self.heal_after is not None:
            return time.monotonic() - self.cut_at >= self.heal_after
        return sim_time >= end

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
        self.host = HostDown(launcher, launcher.scenario)
        self.started = False

    @property
    def log(self) -> list[tuple[float, str]]:
        return sorted(self.processes.log + self.network.log + self.host.log, key=lambda entry: entry[0])

    @property
    def skipped(self) -> list[str]:
        return self.network.skipped + self.host.skipped

    def step(self) -> None:
        t = self.launcher.sim_time()
        if t is None:
            return
        if not self.started:
            self.network.start()
            self.started = True
        self.processes.step(t)
        self.network.step(t)
        self.host.step(t)

    def stop(self) -> None:
        self.network.stop()
