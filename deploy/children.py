"""The launcher's processes: each child's start (its environment and identity), its
signals and its stop.

Every child is started with ``subprocess`` (no ``preexec_fn``: a process forked after a
Zenoh runtime started can hang) in a session of its own, so that one signal to its
process group reaches all its threads and, after the run, any process it left behind
is found by group (``deploy.run.orphans``); and each is told the launcher's PID, so
that it exits by itself should the launcher die.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from deploy.run_dirs import PRIVATE_UMASK
from deploy.supervisor import ROUTER
from protocol import security
from protocol.process import EXIT_GRACE_S

# how long stop() waits after SIGTERM before SIGKILL: longer than a node's own grace, so
# that a process starved of CPU (on two cores, beside everything else) still writes its
# result file; one SIGKILLed leaves its boot unverified in the audit
STOP_GRACE_S = EXIT_GRACE_S + 1.0


@dataclass(eq=False)  # a process: equal only to itself
class Child:
    name: str
    argv: list[str]
    proc: subprocess.Popen | None = None
    peak_uss: int = 0
    peak_rss: int = 0

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc else None


class Children:
    """The world, server, router and robot processes of one launcher, and every process
    group and robot pid the run has had."""

    def __init__(self, run_dir: Path, credentials: dict, controller_root: str | None, deployment, router_login):
        self.dir = run_dir
        self.credentials = credentials  # identity -> its Credentials (none: --insecure)
        self.controller_root = controller_root  # a module:Class found in the working directory
        self.deployment = deployment
        self.router_login = router_login  # a host's router's login at the world's (or None)
        self.world: Child | None = None
        self.server: Child | None = None
        self.router: Child | None = None  # the host's own router, where the world is not
        self.robots: dict[int, Child] = {}
        self.groups: set[int] = set()  # every child's process group (its pid: a session of its own)
        self.pids_seen: set[int] = set()  # every robot process this run has had
        self.killed_at_stop: list[int] = []  # children that outlasted STOP_GRACE_S after SIGTERM

    def all(self) -> list[Child]:
        return [c for c in (self.world, self.router, self.server, *self.robots.values()) if c is not None]

    def spawn(self, child: Child) -> None:
        env = dict(os.environ, FORAGE_PARENT_PID=str(os.getpid()))
        env.pop(security.ENV, None)
        if self.controller_root:
            env["PYTHONPATH"] = os.pathsep.join(filter(None, [self.controller_root, env.get("PYTHONPATH")]))
        if child.name in self.credentials:  # its own identity, by environment, not argv
            env[security.ENV] = self.credentials[child.name].line()
        elif child.name == ROUTER and self.router_login is not None:  # its login at the world's
            env[security.ENV] = self.router_login().line()
        argv = child.argv
        if self.deployment is not None:  # e.g. `ip netns exec NS` for a namespace host
            role = "robots" if child.name.startswith("robot") else child.name
            argv = self.deployment.prefix(role) + argv
        log = security.open_private(self.dir / f"{child.name}.log")
        child.proc = subprocess.Popen(  # every file the child makes: its user's alone
            argv, stdin=subprocess.DEVNULL, stdout=log, stderr=log, env=env, start_new_session=True, umask=PRIVATE_UMASK
        )
        log.close()
        self.groups.add(child.proc.pid)
        if child.name.startswith("robot"):
            self.pids_seen.add(child.proc.pid)

    def reap(self, child: Child) -> bool:
        """Whether a child is gone (one that has ended but not been polled yet is, now)."""
        if child.proc is not None and child.proc.poll() is not None:
            child.proc = None
        return child.proc is None

    def exited(self) -> list[tuple[Child, int]]:
        """The robots, server and router that have ended since last asked, with their codes."""
        out = []
        for child in (*self.robots.values(), self.server, self.router):
            if child is not None and child.proc is not None and (rc := child.proc.poll()) is not None:
                child.proc = None
                out.append((child, rc))
        return out

    def signal(self, child: Child | None, sig: int = signal.SIGKILL) -> None:
        """Signal a child's process group; a SIGKILLed one is reaped at once, so that a
        restart right after finds it gone."""
        if child is not None and child.proc is not None:
            os.killpg(child.proc.pid, sig)
            if sig == signal.SIGKILL:
                child.proc.wait()

    def stop(self) -> None:
        """Stop every child: SIGTERM (and SIGCONT, for a frozen one), then SIGKILL."""
        live = [c.proc for c in self.all() if c.proc is not None and c.proc.poll() is None]
        for proc in live:
            for sig in (signal.SIGTERM, signal.SIGCONT):
                try:
                    os.killpg(proc.pid, sig)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + STOP_GRACE_S
        for proc in live:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.killed_at_stop.append(proc.pid)  # the record says so: its result may be missing
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait()
