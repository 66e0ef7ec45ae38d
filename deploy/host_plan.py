"""What one host of a deployment runs, and how its router is set up: the part of a
deployment file (and of the files it names) that one host's launcher needs."""

from __future__ import annotations

from dataclasses import dataclass, field

from deploy.certs import HostFiles, host_files
from deploy.deployment import Deployment, DeploymentError
from protocol.scenario import Scenario


@dataclass(frozen=True)
class HostPlan:
    name: str
    roles: tuple[str, ...]  # world and/or server
    robot_ids: tuple[int, ...]
    listen: tuple[str, ...] = ()  # the world's host: where the other hosts' routers connect
    connect: tuple[str, ...] = ()  # any other host: the world's router
    # the identities this host's router admits from other hosts, by host: on the world's
    # host each other host's own; elsewhere everything the world's router forwards
    remote: dict[str, list[str]] = field(default_factory=dict)
    files: HostFiles | None = None  # None: --insecure (plain TCP, no certificates)
    link: str | None = None  # the network link a partition of this host takes down
    cut_off: bool = False  # the fault plan's partition is of this host

    @property
    def hub(self) -> bool:
        """Whether this host runs the world, whose router the others connect to."""
        return "world" in self.roles


def plan_host(deployment: Deployment, name: str, scenario: Scenario, insecure: bool = False) -> HostPlan:
    host = deployment.host(name)
    robots = scenario.robots
    deployment.robot_hosts(robots)  # every robot on exactly one host, or a clear error
    deployment.check_faults(scenario)
    insecure = insecure or deployment.insecure
    hub = deployment.hub
    for ep in (*host.listen, *host.connect):
        if ep.startswith("tcp/") and not insecure:
            raise DeploymentError(f"{name}: {ep}: plain TCP between hosts needs --insecure; use tls/")
    if host is hub:
        remote = {h.name: deployment.identities_of(h, robots) for h in deployment.hosts if h is not hub}
    else:
        others = [i for h in deployment.hosts if h is not host for i in deployment.identities_of(h, robots)]
        remote = {hub.name: others}
    files = None if insecure else host_files(deployment, host)
    if files is not None:
        missing = [str(p) for p in (files.ca, files.cert, files.key, files.login) if not p.exists()]
        if host is hub and not files.routers.exists():
            missing.append(str(files.routers))
        if missing:
            raise DeploymentError(f"{name}: missing {', '.join(missing)}: run forage certs --deploy FILE first")
    return HostPlan(
        name=name,
        roles=tuple(r for r in ("world", "server") if r in host.runs),
        robot_ids=tuple(host.robot_ids(robots)),
        listen=host.listen if host is hub else (),
        connect=() if host is hub else host.connect,
        remote=remote,
        files=files,
        link=host.link,
        cut_off=deployment.partitioned_host(scenario) == name,
    )
