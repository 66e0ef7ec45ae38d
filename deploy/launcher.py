"""The launcher: starts the world, the server and one OS process per robot (or, on one
host of several, what that host runs, with its own router), supervises them, and
shuts everything down on completion, Ctrl-C or SIGTERM.

Children are started with ``subprocess`` (no ``preexec_fn``: a process forked after a Zenoh runtime started can hang),
each in its own process group so one signal reaches all its threads, and each
is told the launcher's PID so it exits by itself should the launcher die.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import psutil

from deploy.host_plan import HostPlan
from deploy.run_dirs import PRIVATE_UMASK, given_run_dir, new_run_dir
from deploy.store_audit import audit, brain_faults, robot_counters, robot_reports, stored_totals
from deploy.supervisor import ROUTER, SERVER, StartGate, Supervisor, robot_name, robot_of
from protocol import security
from protocol.process import EXIT_GRACE_S
from protocol.scenario import Scenario
from protocol.session import free_port
from protocol.timing import LOCKSTEP_DEADLINE_S, WORLD_GRACE_S, Clock
from robot_agent.registry import check

# how long stop() waits after SIGTERM before SIGKILL: longer than a node's own grace, so
# that a process starved of CPU (on two cores, beside everything else) still writes its
# result file; one SIGKILLed leaves its boot unverified in the audit
STOP_GRACE_S = EXIT_GRACE_S + 1.0
SAMPLE_PERIOD_S = 1.0  # every child's resident memory once a period, in SLICES turns
# a slice at a time: all 258 processes of a 256-robot run at once took 13-16 ms of CPU in
# one burst. Private memory (USS) means walking a process's page tables, ~0.6 ms a robot
# (all 256 every second took 150-200 ms), so one child's is sampled a slice, in turn, and
# every one's once more when the run has finished
SLICES = 10
# how many nice levels the robots run below the world and the server (--robot-nice); 0,
# since a lower priority makes no measurable difference to a paced start
ROBOT_NICE = 0
# robots starting at once (deploy.supervisor.StartGate): the next one is started when
# fewer than this many are not up yet (the world's progress file counts them)
STARTING_MAX = 16
STARTING_STALL_S = 30.0  # with no robot coming up for this long, start the rest anyway
START_POLL_S = 0.02
UNIX_SOCKETS = os.name == "posix" and os.environ.get("FORAGE_UNIX_SOCKETS", "1") != "0"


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


def _wait_port(port: int, timeout: float, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the world exited with code {proc.returncode} at start-up")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise TimeoutError(f"the world's router did not listen on port {port}")


PREVIOUS_RUN_FILES = (
    "progress.json",
    "record.json",
    "world.json",
    "server.json",
    "server.sqlite",
    "server.sqlite-wal",
    "server.sqlite-shm",
)


class Launcher:
    def __init__(
        self,
        scenario: Scenario,
        clock: Clock = Clock.LOCKSTEP,
        speed: float = 1.0,
        restart: bool = False,
        restart_delay_s: float = 1.0,
        run_dir: str | None = None,
        mem_mib: int | None = None,
        deadline_s: float = LOCKSTEP_DEADLINE_S,
        extra_world_args: list[str] | None = None,
        deployment=None,
        lease_ms: int | None = None,
        robot_nice: int = ROBOT_NICE,
        starting_max: int = STARTING_MAX,
        insecure: bool = False,
        host: HostPlan | None = None,
        run: str | None = None,
        world_grace_s: float = WORLD_GRACE_S,
        frames_by_sim_time: bool = False,
    ):
        self.scenario = scenario
        self.frames_by_sim_time = frames_by_sim_time  # a trace is recorded: its frames by simulated time
        self.controller = check(scenario)  # an unusable controller: one line, no process started
        self.plan = host  # one host of several (deploy.host_agent); None: this machine runs it all
        self.host_name = host.name if host else security.LOCAL_HOST
        self.roles = host.roles if host else (security.WORLD, SERVER)
        self.robot_ids = list(host.robot_ids if host else range(scenario.robots))
        self.clock = clock
        self.speed = speed
        self.run = run or f"run-{os.getpid()}-{secrets.token_hex(3)}"
        self.dir = given_run_dir(Path(run_dir)) if run_dir else new_run_dir(name=self.run)
        self.deployment = deployment
        self.lease_ms = lease_ms
        self.world_grace_s = world_grace_s
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.local_endpoint = self.endpoint  # what this machine's own children connect to
        if deployment is not None:
            self.listen = deployment.endpoints("world")[0]
            self.endpoint = self.local_endpoint = self.listen[0]
        else:
            self.listen = [self.endpoint]
            sock = self.dir / "router.sock"
            # a Unix socket beside the TCP port (which the dashboard and other machines use):
            # no TCP stack per message, a sixth less of a robot's CPU per wake
            if UNIX_SOCKETS and len(str(sock)) < 100:  # (the kernel's limit is 108 bytes)
                self.local_endpoint = f"unixsock-stream/{sock}"
                self.listen.append(self.local_endpoint)
            if host is not None:  # the host's router: local clients here, other hosts below
                self.endpoint = self.local_endpoint
                self.listen = [self.local_endpoint, *host.listen] if host.hub else [self.local_endpoint]
        self.mem_mib = mem_mib
        self.robot_nice = robot_nice
        self.starting_max = starting_max
        self.deadline_s = deadline_s
        self.extra_world_args = extra_world_args or []
        security.write_private(self.dir / "scenario.json", json.dumps(scenario.to_dict()))
        # what the record says of the controller, resolved here: the world builds no brain
        security.write_private(self.dir / "controller.json", json.dumps(self.controller.record_fields(scenario)))
        self.insecure = insecure
        self.credentials: dict[str, security.Credentials] = {}
        self.users_file = self.dir / "users.txt"  # the router's dictionary
        self.observer_file = self.dir / "observer.credentials"  # for forage dash and others
        if not insecure:
            roles = tuple(r for r in self.roles if r != security.WORLD) if host else self.roles
            self.credentials = security.new_credentials(security.identities(self.robot_ids, roles))
            routers = host.files.routers.read_text() if host and host.hub and host.files else ""
            security.write_dictionary(self.users_file, self.credentials, routers)
            security.write_private(self.observer_file, self.credentials[security.OBSERVER].line() + "\n")
        if host is not None:
            self._write_router_config(host)
        # how an outside client finds this run (no secret in it: a path to one); written by
        # start() once the run listens, so a client that finds it can connect
        self.connect_file = self.dir / "connect.json"
        self.world: Child | None = None
        self.server: Child | None = None
        self.router: Child | None = None  # the host's own router, where the world is not
        self.robots: dict[int, Child] = {}
        self.world_done = False  # a host without the world: its agent saw the run end
        self.heard_time: float | None = None  # ... and the world's time it last heard
        self.lost_for_good = False  # faults.host_down with no return: this host's part is over
        self.count_up = None  # a host without the world: how many of its robots are up
        self.on_router_up = None  # called once the host's router (or the world) is started
        self.last_sample = 0.0
        self.sample_next = 0  # the first child of the next slice sampled
        self.uss_next = 0  # the next child whose private memory is sampled
        self.rss: dict[str, int] = {}  # each live child's resident memory when last sampled
        self.pids_seen: set[int] = set()  # every robot process this run has had
        self.groups: set[int] = set()  # every child's process group (its pid: a session of its own)
        self.killed_at_stop: list[int] = []  # children that outlasted STOP_GRACE_S after SIGTERM
        self.started_at = time.time()
        self.supervisor = Supervisor(restart, restart_delay_s)
        self.gate = StartGate(starting_max, STARTING_STALL_S, time.monotonic())
        self.monitor_failures: list[str] = []  # the monitor's errors (the run went on without it)

    def connect_info(self) -> dict[str, Any]:
        return {
            "run": self.run,
            "endpoint": self.endpoint,
            "credentials": None if self.insecure else str(self.observer_file),
            "insecure": self.insecure,
        }

    def _write_router_config(self, host: HostPlan) -> None:
        """The host's router's access rules and TLS section, as files its command names."""
        prefix = f"swarm/{self.run}"
        self.acl_file = self.tls_file = None
        if not self.insecure:
            acl = security.access_control(prefix, list(self.credentials), host.name, host.remote)
            self.acl_file = self.dir / "acl.json"
            security.write_private(self.acl_file, json.dumps(acl))
        if host.files is not None:
            self.tls_file = self.dir / "tls.json"
            security.write_private(self.tls_file, json.dumps(host.files.tls(listen=host.hub)))

    def _router_options(self) -> list[str]:
        opts = [] if self.insecure else ["--users", str(self.users_file)]
        if self.plan is not None:
            opts += ["--acl", str(self.acl_file)] if self.acl_file else []
            opts += ["--tls", str(self.tls_file)] if self.tls_file else []
        return opts

    def own_credentials(self, identity: str) -> security.Credentials | None:
        """An identity's credentials (None when the run is --insecure)."""
        return self.credentials.get(identity)

    # -- processes --------------------------------------------------------------
    def _common(self) -> list[str]:
        lease = ["--lease-ms", str(self.lease_ms)] if self.lease_ms else []
        return ["--run", self.run, "--scenario-json", str(self.dir / "scenario.json"), *lease]

    def _grace(self) -> list[str]:
        """How long a robot or the server outlives a world it cannot reach (a partition)."""
        return ["--world-grace", str(self.world_grace_s)] if self.world_grace_s != WORLD_GRACE_S else []

    def _connect(self, role: str) -> list[str]:
        if self.deployment is None:  # this machine, or one host's own router
            return ["--connect", self.local_endpoint]
        return [a for e in self.deployment.endpoints(role)[1] for a in ("--connect", e)]

    def _spawn(self, child: Child) -> None:
        env = dict(os.environ, FORAGE_PARENT_PID=str(os.getpid()))
        env.pop(security.ENV, None)
        if self.controller.root:  # a module:Class found in the working directory
            env["PYTHONPATH"] = os.pathsep.join(filter(None, [self.controller.root, env.get("PYTHONPATH")]))
        if child.name in self.credentials:  # its own identity, by environment, not argv
            env[security.ENV] = self.credentials[child.name].line()
        elif child.name == ROUTER and self.plan.files is not None:  # its login at the world's
            env[security.ENV] = self.plan.files.router_login().line()
        argv = child.argv
        if self.deployment is not None:  # e.g. `ip netns exec NS` for a namespace host
            role = "robots" if child.name.startswith("robot") else child.name
            argv = self.deployment.prefix(role) + argv
        log = security.open_private(self.dir / f"{child.name}.log")
        child.proc = subprocess.Popen(  # every file the child makes: its user's alone
            argv, stdin=subprocess.DEVNULL, stdout=log, stderr=log, env=env, start_new_session=True, umask=PRIVATE_UMASK
        )
        log.close()
        self.groups.add(child.proc.pid)  # its own process group: what stop() signals, and orphans are sought in

    def robot_argv(self, rid: int, restarts: int) -> list[str]:
        argv = [
            sys.executable,
            "-m",
            "robot_agent",
            "--id",
            str(rid),
            *self._common(),
            *self._grace(),
            *self._connect("robots"),
            "--restarts",
            str(restarts),
            "--clock",
            self.clock,
            "--result",
            str(self.dir / f"robot-{rid}-{{boot}}.json"),
        ]
        if self.mem_mib is not None:
            argv += ["--mem-mib", str(self.mem_mib)]
        if self.robot_nice:
            argv += ["--nice", str(self.robot_nice)]
        if not self.controller.built_in:  # resolved here once, not by a scan in every robot
            argv += ["--controller", self.controller.ref]
        return argv

    def server_argv(self) -> list[str]:
        return [
            sys.executable,
            "-m",
            "central_server",
            *self._common(),
            *self._grace(),
            *self._connect("server"),
            "--db",
            str(self.dir / "server.sqlite"),
            "--clock",
            self.clock,
            "--result",
            str(self.dir / "server.json"),
            *(["--frames-by-sim-time"] if self.frames_by_sim_time else []),
        ]

    def start(self) -> None:
        # a --run-dir used before keeps the last run's files: not this run's count, time,
        # endpoint, store, results or end (its logs are written anew)
        for old in (*PREVIOUS_RUN_FILES, self.connect_file.name):
            (self.dir / old).unlink(missing_ok=True)
        for old in self.dir.glob("robot-*.json"):
            old.unlink(missing_ok=True)
        if security.WORLD in self.roles:
            self._start_world()
        else:
            self.router = Child(ROUTER, self.router_argv())
            self._spawn(self.router)
        security.write_private(self.connect_file, json.dumps(self.connect_info(), indent=1) + "\n")
        if self.on_router_up is not None:  # (a host's agent attaches to its router here)
            self.on_router_up(self)
        if SERVER in self.roles:
            self.server = Child(SERVER, self.server_argv())
            self._spawn(self.server)
        self.gate = StartGate(self.starting_max, STARTING_STALL_S, time.monotonic())
        for i, rid in enumerate(self.robot_ids):
            if self.gate.must_wait(i):
                while self._starting() and not self.gate.ready(i, self.robots_up(), time.monotonic()):
                    time.sleep(START_POLL_S)
            child = Child(robot_name(rid), self.robot_argv(rid, 0))
            self._spawn(child)
            self.robots[rid] = child

    def _starting(self) -> bool:
        """Whether the robots may still be waited for (the world, or the router, still runs)."""
        anchor = self.world or self.router
        return anchor.proc is not None and anchor.proc.poll() is None

    def router_argv(self) -> list[str]:
        plan = self.plan
        return [
            sys.executable,
            "-m",
            "deploy.router",
            "--run",
            self.run,
            *[a for e in self.listen for a in ("--listen", e)],
            *[a for e in plan.connect for a in ("--connect", e)],
            *(["--lease-ms", str(self.lease_ms)] if self.lease_ms else []),
            *self._router_options(),
        ]

    def _start_world(self) -> None:
        world_argv = [
            sys.executable,
            "-m",
            "world",
            *self._common(),
            "--mode",
            "router",
            *[a for e in self.listen for a in ("--listen", e)],
            "--clock",
            self.clock,
            "--speed",
            str(self.speed),
            "--deadline",
            str(self.deadline_s),
            "--result",
            str(self.dir / "world.json"),
            "--progress",
            str(self.dir / "progress.json"),
            "--controller-json",
            str(self.dir / "controller.json"),
            "--startup",
            str(30 + self.scenario.robots),
            *self._router_options(),
            *(["--frames-by-sim-time"] if self.frames_by_sim_time else []),
            *self.extra_world_args,
        ]
        self.world = Child("world", world_argv)
        self._spawn(self.world)
        if self.deployment is None and self.plan is None:  # else the clients' retries cover it
            _wait_port(self.port, 30.0, self.world.proc)

    @property
    def events(self) -> list[tuple[float, str]]:
        return self.supervisor.events

    @property
    def supervise_server(self) -> bool:
        return self.supervisor.supervise_server

    @supervise_server.setter
    def supervise_server(self, on: bool) -> None:
        self.supervisor.supervise_server = on

    @property
    def robots_injected(self) -> set[int]:
        return self.supervisor.robots_injected

    def _progress(self, field: str) -> float | None:
        """One field of the world's progress file (None while it is not there)."""
        try:
            return float(json.loads((self.dir / "progress.json").read_text())[field])
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def robots_up(self) -> int:
        """How many robots the world has seen come up before its clock started (on a host
        without the world, how many of its own its agent has seen)."""
        if self.world is None:
            return self.count_up() if self.count_up else 0
        return int(self._progress("robots_up") or 0)

    def sim_time(self) -> float | None:
        """The world's simulated time (None before the run starts): from its progress file,
        or on a host without the world, as its agent last heard it in the telemetry."""
        return self._progress("time_s") if self.plan is None or self.plan.hub else self.heard_time

    def stored(self) -> dict[str, int] | None:
        """What the server's SQLite file holds, read here after the run (the source of truth)."""
        return stored_totals(self.dir / "server.sqlite")

    def children(self) -> list[Child]:
        return [c for c in (self.world, self.router, self.server, *self.robots.values()) if c is not None]

    # -- supervision --------------------------------------------------------------
    def poll(self) -> int | None:
        """One supervision step; the world's exit code once it has finished."""
        now = time.monotonic()
        for child in (*self.robots.values(), self.server, self.router):
            if child is not None and child.proc is not None and (rc := child.proc.poll()) is not None:
                child.proc = None
                self.supervisor.exited(child.name, rc, now)
        world_running = self.world.proc.poll() is None if self.world else not self.world_done
        for spawn in self.supervisor.due(now, world_running):
            self._restart(self._child(spawn.name), now)
        if now - self.last_sample >= SAMPLE_PERIOD_S / SLICES:
            self.sample_memory()
            self.last_sample = now
        if self.world is not None:
            return self.world.proc.poll()
        if self.world_done or self.lost_for_good:
            return 0
        return 0 if self._robots_finished() and not self.supervisor.host_down else None

    def _robots_finished(self) -> bool:
        """A host without the world: its robots have all ended by themselves (the world
        gone for good) and none is to come back."""
        return all(c.proc is None for c in self.robots.values()) and not any(
            robot_of(n) is not None for n in self.supervisor.restart_at
        )

    def _child(self, name: str) -> Child:
        if name == ROUTER:
            return self.router
        rid = robot_of(name)
        return self.server if rid is None else self.robots[rid]

    def _restart(self, child: Child, now: float) -> None:
        restarts = self.supervisor.spawned(child.name, now)
        rid = robot_of(child.name)
        if rid is not None:
            child.argv = self.robot_argv(rid, restarts)
        self._spawn(child)

    def _reap(self, child: Child) -> bool:
        """Whether a child is gone (one that has ended but not been polled yet is, now)."""
        if child.proc is not None and child.proc.poll() is not None:
            child.proc = None
        return child.proc is None

    def sample_memory(self, full: bool = False) -> None:
        """The next slice of the live children (all with ``full``): each one's resident
        memory now (``rss``, by name) and its peak resident memory (the kernel's
        high-water mark); and the private memory of the next child in turn (all)."""
        live = [c for c in self.children() if c.proc is not None]
        if full:
            picked, uss = live, live
        else:
            start = self.sample_next % max(1, len(live))
            picked = (live[start:] + live[:start])[: -(-len(live) // SLICES)]
            self.sample_next = start + len(picked)
            self.uss_next %= max(1, len(live))
            uss = live[self.uss_next : self.uss_next + 1]
            self.uss_next += 1
        alive = {c.name for c in live}
        self.rss = {name: v for name, v in self.rss.items() if name in alive}
        for child in picked:
            try:
                self.rss[child.name] = rss = psutil.Process(child.proc.pid).memory_info().rss
            except (psutil.Error, OSError):
                continue
            child.peak_rss = max(child.peak_rss, rss, _high_water_rss(child.proc.pid))
        for child in uss:
            try:
                child.peak_uss = max(child.peak_uss, psutil.Process(child.proc.pid).memory_full_info().uss)
            except (psutil.Error, OSError):
                pass

    def kill_robot(self, rid: int, sig: int = signal.SIGKILL) -> None:
        proc = self.robots[rid].proc
        if proc is not None:
            os.killpg(proc.pid, sig)
            if sig == signal.SIGKILL:
                proc.wait()  # reaped now, so a restart right after finds it gone

    def respawn_robot(self, rid: int) -> None:
        """A new process for robot ``rid`` (its body is taken over, with a new boot id)."""
        if self._reap(self.robots[rid]):  # else still alive: nothing to restart
            self._restart(self.robots[rid], time.monotonic())

    def lose_host(self) -> None:
        """This host is lost (faults.host_down): every process it runs, its router too,
        ends by SIGKILL, and nothing is restarted until ``regain_host``."""
        self.supervisor.host_down = True
        for child in (*self.robots.values(), self.router):
            if child is not None and child.proc is not None:
                os.killpg(child.proc.pid, signal.SIGKILL)
                child.proc.wait()

    def regain_host(self) -> None:
        """The lost host is back: its router, then each robot, with new boot ids."""
        self.supervisor.host_down = False
        now = time.monotonic()
        if self.router is not None and self._reap(self.router):
            self._restart(self.router, now)
        for child in self.robots.values():
            if self._reap(child):
                self._restart(child, now)

    def respawn_server(self) -> None:
        if self._reap(self.server):
            self._restart(self.server, time.monotonic())

    def kill_server(self, sig: int = signal.SIGKILL) -> None:
        if self.server and self.server.proc is not None:
            os.killpg(self.server.proc.pid, sig)
            if sig == signal.SIGKILL:
                self.server.proc.wait()

    # -- shutdown -------------------------------------------------------------------
    def stop(self) -> None:
        """Stop every child: SIGTERM (and SIGCONT, for a frozen one), then SIGKILL."""
        live = [c.proc for c in self.children() if c.proc is not None and c.proc.poll() is None]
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

    def processes(self) -> dict[str, Any]:
        """This launcher's processes: robots, pids, restarts, start gate, memory."""
        mib = 1024 * 1024
        robots = list(self.robots.values())
        return {
            "host": self.host_name,
            "robots": len(robots),
            "robot_ids": list(self.robots),
            "robot_pids_seen": sorted({c.pid for c in robots if c.pid} | self.pids_seen),
            "robot_restarts": sum(n for name, n in self.supervisor.restarts.items() if robot_of(name) is not None),
            "server_restarts": self.supervisor.restarts[SERVER],
            "router_restarts": self.supervisor.restarts[ROUTER],
            "robot_starts_held": self.gate.held,  # until fewer than starting_max were coming up
            "robot_starts_stalled": self.gate.stalled,  # started after STARTING_STALL_S anyway
            "memory_errors": self.supervisor.memory_errors,
            "robot_peak_uss_mib": [round(c.peak_uss / mib, 2) for c in robots],
            "robot_peak_rss_mib": [round(c.peak_rss / mib, 2) for c in robots],
            "world_peak_rss_mib": round(self.world.peak_rss / mib, 2) if self.world else None,
            "monitor_failures": self.monitor_failures,
            "killed_at_stop": list(self.killed_at_stop),
        }

    def host_record(self) -> dict[str, Any]:
        """A host without the world: what its launcher saw (the world's host has the run's record)."""
        return {
            "run": self.run,
            "host": self.host_name,
            "processes": self.processes(),
            "robot_counters": self.robot_counters(),
        }

    def robot_counters(self) -> dict[str, int]:
        """This host's robots' own counters, summed over the result files they wrote at
        exit (a SIGKILLed process writes none)."""
        return robot_counters(robot_reports(self.dir))

    def record(self) -> dict[str, Any]:
        world = json.loads((self.dir / "world.json").read_text())
        server_file = self.dir / "server.json"
        server = json.loads(server_file.read_text()) if server_file.exists() else {}
        world["processes"] = self.processes()
        reports = robot_reports(self.dir)
        world["audit"] = audit(self.dir / "server.sqlite", world.get("bound_boots", []), server, reports)
        server["audit"] = world["audit"]["ok"]
        world["server"] = server
        world["store"] = self.stored()
        world["run"] = self.run
        world["security"] = {"authentication": not self.insecure, "access_control": not self.insecure}
        world["robot_counters"] = self.robot_counters()
        if faults := brain_faults(reports):  # only then, as in process
            world["brain_faults"] = faults
        return world


def _high_water_rss(pid: int) -> int:
    """The kernel's peak resident set of a process (VmHWM), so a peak between samples counts;
    0 where /proc has no such line."""
    try:
        with open(f"/proc/{pid}/status", "rb") as f:
            for line in f:
                if line.startswith(b"VmHWM:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return 0
