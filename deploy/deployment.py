"""Deployment files: which host runs which processes, and their Zenoh endpoints.

A host is a machine, or a Linux network namespace standing in for one. Roles
are ``world``, ``server`` and ``robots``; the world is the router and listens
on its host's ``listen`` endpoints; the others connect to its ``connect`` list.
See deploy/netns_two_hosts.toml.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from protocol.scenario import read_toml

ROLES = ("world", "server", "robots")


class DeploymentError(ValueError):
    """The deployment file is invalid; the message names the entry."""


@dataclass(frozen=True)
class Host:
    name: str
    runs: tuple[str, ...]
    netns: str | None = None
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    link: str | None = None  # the host's network device (partitions and packet loss act on it)


@dataclass(frozen=True)
class Deployment:
    hosts: tuple[Host, ...] = field(default_factory=tuple)

    def host_of(self, role: str) -> Host:
        return next(h for h in self.hosts if role in h.runs)

    def prefix(self, role: str) -> list[str]:
        """What the command of a process of ``role`` runs under (its namespace)."""
        ns = self.host_of(role).netns
        return ["ip", "netns", "exec", ns] if ns else []

    def endpoints(self, role: str) -> tuple[list[str], list[str]]:
        host = self.host_of(role)
        return list(host.listen), list(host.connect)


def load_deployment(path: str | Path) -> Deployment:
    data = read_toml(path, "deployment file", DeploymentError)
    hosts = []
    for i, h in enumerate(data.get("hosts", [])):
        name = h.get("name", f"hosts[{i}]")
        runs = tuple(h.get("runs", ()))
        bad = [r for r in runs if r not in ROLES]
        if not runs or bad:
            raise DeploymentError(f"{name}.runs: expected some of {', '.join(ROLES)}, got {runs}")
        for key in ("listen", "connect"):
            if not all(isinstance(e, str) and "/" in e for e in h.get(key, ())):
                raise DeploymentError(f"{name}.{key}: endpoints look like tcp/10.0.0.1:7447")
        hosts.append(
            Host(
                name=name,
                runs=runs,
                netns=h.get("netns"),
                link=h.get("link"),
                listen=tuple(h.get("listen", ())),
                connect=tuple(h.get("connect", ())),
            )
        )
    for role in ROLES:
        owners = [h.name for h in hosts if role in h.runs]
        if len(owners) != 1:
            raise DeploymentError(f"{role}: must run on exactly one host, found {owners or 'none'}")
    dep = Deployment(tuple(hosts))
    if not dep.host_of("world").listen:
        raise DeploymentError(f"{dep.host_of('world').name}.listen: the world's router needs an endpoint to listen on")
    for role in ("server", "robots"):
        if not dep.host_of(role).connect and dep.host_of(role) is not dep.host_of("world"):
            raise DeploymentError(f"{dep.host_of(role).name}.connect: needs the router's endpoint")
    return dep
