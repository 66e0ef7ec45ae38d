"""The launcher: starts the world, the server and one OS process per robot (or, on one
host of several, what that host runs, with its own router), supervises them, and
shuts everything down on completion, Ctrl-C or SIGTERM.

Its parts, each the only writer of its own fields (after Dask's ``Nanny`` /
``WorkerProcess`` / ``WorkerMemoryManager`` split): the run directory's files
(``deploy.run_files``), endpoints and command lines (``deploy.commands``), the processes
(``deploy.children``, by process group), their memory (``deploy.memory_sampler``), the
supervision rules (``deploy.supervisor``), the fault plan's door
(``deploy.fault_actions``) and the record (``deploy.run_record``). This module wires them
and runs the supervision loop's step.
"""

from __future__ import annotations

import os
import secrets
import time
from pathlib import Path
from typing import Any

from central_server import strategies
from deploy.agent_link import AgentLink
from deploy.children import Child, Children
from deploy.commands import Commands, Endpoints, wait_port
from deploy.fault_actions import FaultActions
from deploy.host_plan import HostPlan
from deploy.memory_sampler import MemorySampler
from deploy.run_dirs import given_run_dir, new_run_dir
from deploy.run_files import RunFiles
from deploy.run_record import host_record, processes, run_record
from deploy.store_audit import stored_totals
from deploy.supervisor import ROUTER, SERVER, StartGate, Supervisor, robot_name, robot_of
from protocol import security
from protocol.scenario import Scenario
from protocol.timing import LOCKSTEP_DEADLINE_S, WORLD_GRACE_S, Clock
from robot_agent.registry import check
from world import hooks
from world.core import check_placement

# how many nice levels the robots run below the world and the server (--robot-nice); 0,
# since a lower priority makes no measurable difference to a paced start
ROBOT_NICE = 0
# robots starting at once (deploy.supervisor.StartGate): the next one is started when
# fewer than this many are not up yet (the world's progress file counts them)
STARTING_MAX = 16
STARTING_STALL_S = 30.0  # with no robot coming up for this long, start the rest anyway
START_POLL_S = 0.02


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
        self.controller = check(scenario)  # an unusable controller: one line, no process started
        self.strategy = strategies.check(scenario)  # and an unusable server strategy
        hooks.check(scenario)  # and an unusable world hook
        check_placement(scenario)  # and resources that cannot be placed
        self.plan = host  # one host of several (deploy.host_agent); None: this machine runs it all
        self.host_name = host.name if host else security.LOCAL_HOST
        self.roles = host.roles if host else (security.WORLD, SERVER)
        self.robot_ids = list(host.robot_ids if host else range(scenario.robots))
        self.clock, self.speed, self.insecure = clock, speed, insecure
        self.run = run or f"run-{os.getpid()}-{secrets.token_hex(3)}"
        self.dir = given_run_dir(Path(run_dir)) if run_dir else new_run_dir(name=self.run)
        self.deployment = deployment
        self.endpoints = Endpoints.of(self.dir, deployment, host)
        self.files = RunFiles(self.dir, self.run, scenario, self.plugins(scenario))
        if not insecure:
            roles = tuple(r for r in self.roles if r != security.WORLD) if host else self.roles
            self.files.write_credentials(security.identities(self.robot_ids, roles), host)
        if host is not None:
            self.files.write_router_config(host, insecure)
        self.commands = Commands(
            run=self.run, dir=self.dir, robots=scenario.robots, clock=clock, endpoints=self.endpoints,
            deployment=deployment, plan=host, lease_ms=lease_ms, world_grace_s=world_grace_s,
            mem_mib=mem_mib, robot_nice=robot_nice, speed=speed, deadline_s=deadline_s,
            controller_ref=None if self.controller.built_in else self.controller.ref,
            frames_by_sim_time=frames_by_sim_time, router_options=self.files.router_options(insecure, host),
            extra_world_args=extra_world_args or [],
        )  # fmt: skip
        router_login = host.files.router_login if host and host.files else None
        root = self.controller.root or self.strategy.root  # a plugin found in the working directory
        self.procs = Children(self.dir, self.files.credentials, root, deployment, router_login)
        self.sampler = MemorySampler()
        self.supervisor = Supervisor(restart, restart_delay_s)
        self.fault_actions = FaultActions(self.procs, self.supervisor, self._restart)
        self.starting_max = starting_max
        self.gate = StartGate(starting_max, STARTING_STALL_S, time.monotonic())
        self.started_at = time.time()
        self.monitor_failures: list[str] = []  # the monitor's errors (the run went on without it)
        self.agent = AgentLink()  # a host without the world: what its agent hears

    # -- what others read (each part's own, read here) ------------------------------------
    endpoint = property(lambda self: self.endpoints.endpoint)
    local_endpoint = property(lambda self: self.endpoints.local_endpoint)
    world = property(lambda self: self.procs.world)
    server = property(lambda self: self.procs.server)
    robots = property(lambda self: self.procs.robots)
    rss = property(lambda self: self.sampler.rss)
    events = property(lambda self: self.supervisor.events)
    connect_file = property(lambda self: self.files.connect_file)
    credentials = property(lambda self: self.files.credentials)

    def plugins(self, scenario: Scenario) -> dict[str, Any]:
        """What the record carries of its controller and its server strategy."""
        return {**self.controller.record_fields(scenario), **self.strategy.record_fields(scenario)}

    def children(self) -> list[Child]:
        return self.procs.all()

    def connect_info(self) -> dict[str, Any]:
        return {
            "run": self.run,
            "endpoint": self.endpoint,
            "credentials": None if self.insecure else str(self.files.observer_file),
            "insecure": self.insecure,
        }

    def own_credentials(self, identity: str) -> security.Credentials | None:
        """An identity's credentials (None when the run is --insecure)."""
        return self.files.credentials.get(identity)

    def robot_argv(self, rid: int, restarts: int) -> list[str]:
        return self.commands.robot(rid, restarts)

    def robots_up(self) -> int:
        """How many robots the world has seen come up before its clock started (on a host
        without the world, how many of its own its agent has seen)."""
        if self.world is None:
            return self.agent.count_up() if self.agent.count_up else 0
        return int(self.files.progress("robots_up") or 0)

    def sim_time(self) -> float | None:
        """The world's simulated time (None before the run starts): from its progress file,
        or on a host without the world, as its agent last heard it in the telemetry."""
        return self.files.progress("time_s") if self.plan is None or self.plan.hub else self.agent.heard_time

    def stored(self) -> dict[str, int] | None:
        """What the server's SQLite file holds, read here after the run (the source of truth)."""
        return stored_totals(self.dir / "server.sqlite")

    # -- start ------------------------------------------------------------------------------
    def start(self) -> None:
        self.files.clear_previous()
        procs = self.procs
        if security.WORLD in self.roles:
            procs.world = Child("world", self.commands.world())
            procs.spawn(procs.world)
            if self.deployment is None and self.plan is None:  # else the clients' retries cover it
                wait_port(self.endpoints.port, 30.0, procs.world.proc)
        else:
            procs.router = Child(ROUTER, self.commands.router())
            procs.spawn(procs.router)
        self.files.write_connect(self.connect_info())
        if self.agent.on_router_up is not None:  # (a host's agent attaches to its router here)
            self.agent.on_router_up(self)
        if SERVER in self.roles:
            procs.server = Child(SERVER, self.commands.server())
            procs.spawn(procs.server)
        self.gate = StartGate(self.starting_max, STARTING_STALL_S, time.monotonic())
        for i, rid in enumerate(self.robot_ids):
            if self.gate.must_wait(i):
                while self._starting() and not self.gate.ready(i, self.robots_up(), time.monotonic()):
                    time.sleep(START_POLL_S)
            procs.robots[rid] = Child(robot_name(rid), self.robot_argv(rid, 0))
            procs.spawn(procs.robots[rid])

    def _starting(self) -> bool:
        """Whether the robots may still be waited for (the world, or the router, still runs)."""
        anchor = self.procs.world or self.procs.router
        return anchor.proc is not None and anchor.proc.poll() is None

    # -- supervision --------------------------------------------------------------------------
    def poll(self) -> int | None:
        """One supervision step; the world's exit code once it has finished."""
        now = time.monotonic()
        for child, rc in self.procs.exited():
            self.supervisor.exited(child.name, rc, now)
        world_running = self.world.proc.poll() is None if self.world else not self.agent.world_done
        for spawn in self.supervisor.due(now, world_running):
            self._restart(self._child(spawn.name), now)
        if self.sampler.due(now):
            self.sampler.sample(self.children())
        if self.world is not None:
            return self.world.proc.poll()
        if self.agent.world_done or self.fault_actions.lost_for_good:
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
            return self.procs.router
        rid = robot_of(name)
        return self.server if rid is None else self.robots[rid]

    def _restart(self, child: Child, now: float) -> None:
        restarts = self.supervisor.spawned(child.name, now)
        rid = robot_of(child.name)
        if rid is not None:
            child.argv = self.robot_argv(rid, restarts)
        self.procs.spawn(child)

    def stop(self) -> None:
        self.procs.stop()

    def monitor_failed(self, what: str) -> None:
        """The monitor's error: the run goes on without it, and its record says so."""
        self.monitor_failures.append(what)

    # -- the record ----------------------------------------------------------------------------
    def processes(self) -> dict[str, Any]:
        return processes(self.host_name, self.procs, self.supervisor, self.gate, self.monitor_failures)

    def record(self) -> dict[str, Any]:
        return run_record(self.dir, self.run, self.processes(), self.insecure)

    def host_record(self) -> dict[str, Any]:
        return host_record(self.dir, self.run, self.host_name, self.processes())
