"""Where the run listens, and the command line of each process the launcher starts."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from deploy.host_plan import HostPlan
from protocol.session import free_port
from protocol.timing import WORLD_GRACE_S, Clock

UNIX_SOCKETS = os.name == "posix" and os.environ.get("FORAGE_UNIX_SOCKETS", "1") != "0"


@dataclass
class Endpoints:
    """The world's (or a host's router's) listening endpoints, and the one this machine's
    own children connect to."""

    port: int
    endpoint: str  # what an outside client (the dashboard, another machine) connects to
    local_endpoint: str
    listen: list[str] = field(default_factory=list)

    @classmethod
    def of(cls, run_dir: Path, deployment, host: HostPlan | None) -> Endpoints:
        port = free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        if deployment is not None:
            listen = deployment.endpoints("world")[0]
            return cls(port, listen[0], listen[0], listen)
        own = cls(port, endpoint, endpoint, [endpoint])
        sock = run_dir / "router.sock"
        # a Unix socket beside the TCP port (which the dashboard and other machines use):
        # no TCP stack per message, a sixth less of a robot's CPU per wake
        if UNIX_SOCKETS and len(str(sock)) < 100:  # (the kernel's limit is 108 bytes)
            own.local_endpoint = f"unixsock-stream/{sock}"
            own.listen.append(own.local_endpoint)
        if host is not None:  # the host's router: local clients here, other hosts below
            own.endpoint = own.local_endpoint
            own.listen = [own.local_endpoint, *host.listen] if host.hub else [own.local_endpoint]
        return own


@dataclass
class Commands:
    """The argv of the world, the server, a robot and a host's router for one run."""

    run: str
    dir: Path
    robots: int
    clock: Clock
    endpoints: Endpoints
    deployment: object | None = None
    plan: HostPlan | None = None
    lease_ms: int | None = None
    world_grace_s: float = WORLD_GRACE_S
    mem_mib: int | None = None
    robot_nice: int = 0
    controller_ref: str | None = None  # a plugin's module:Class (None: a built-in)
    speed: float = 1.0
    deadline_s: float = 2.0
    frames_by_sim_time: bool = False
    router_options: list[str] = field(default_factory=list)
    extra_world_args: list[str] = field(default_factory=list)

    def _common(self) -> list[str]:
        lease = ["--lease-ms", str(self.lease_ms)] if self.lease_ms else []
        return ["--run", self.run, "--scenario-json", str(self.dir / "scenario.json"), *lease]

    def _grace(self) -> list[str]:
        """How long a robot or the server outlives a world it cannot reach (a partition)."""
        return ["--world-grace", str(self.world_grace_s)] if self.world_grace_s != WORLD_GRACE_S else []

    def _connect(self, role: str) -> list[str]:
        if self.deployment is None:  # this machine, or one host's own router
            return ["--connect", self.endpoints.local_endpoint]
        return [a for e in self.deployment.endpoints(role)[1] for a in ("--connect", e)]

    def _frames(self) -> list[str]:
        return ["--frames-by-sim-time"] if self.frames_by_sim_time else []

    def robot(self, rid: int, restarts: int) -> list[str]:
        argv = [sys.executable, "-m", "robot_agent", "--id", str(rid), *self._common(), *self._grace()]
        argv += [*self._connect("robots"), "--restarts", str(restarts), "--clock", self.clock]
        argv += ["--result", str(self.dir / f"robot-{rid}-{{boot}}.json")]
        if self.mem_mib is not None:
            argv += ["--mem-mib", str(self.mem_mib)]
        if self.robot_nice:
            argv += ["--nice", str(self.robot_nice)]
        if self.controller_ref:  # resolved once by the launcher, not by a scan in every robot
            argv += ["--controller", self.controller_ref]
        return argv

    def server(self) -> list[str]:
        argv = [sys.executable, "-m", "central_server", *self._common(), *self._grace(), *self._connect("server")]
        argv += ["--db", str(self.dir / "server.sqlite"), "--clock", self.clock]
        return [*argv, "--result", str(self.dir / "server.json"), *self._frames()]

    def router(self) -> list[str]:
        argv = [sys.executable, "-m", "deploy.router", "--run", self.run]
        argv += [a for e in self.endpoints.listen for a in ("--listen", e)]
        argv += [a for e in self.plan.connect for a in ("--connect", e)]
        argv += ["--lease-ms", str(self.lease_ms)] if self.lease_ms else []
        return [*argv, *self.router_options]

    def world(self) -> list[str]:
        d = self.dir
        argv = [sys.executable, "-m", "world", *self._common(), "--mode", "router"]
        argv += [a for e in self.endpoints.listen for a in ("--listen", e)]
        argv += ["--clock", self.clock, "--speed", str(self.speed), "--deadline", str(self.deadline_s)]
        argv += ["--result", str(d / "world.json"), "--progress", str(d / "progress.json")]
        argv += ["--controller-json", str(d / "controller.json"), "--startup", str(30 + self.robots)]
        return [*argv, *self.router_options, *self._frames(), *self.extra_world_args]


def wait_port(port: int, timeout: float, proc: subprocess.Popen) -> None:
    """Until the world's router listens on ``port`` (or the world has exited)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the world exited with code {proc.returncode} at start-up")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise TimeoutError(f"the world's router did not listen on port {port}")
