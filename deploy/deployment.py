"""Deployment files: the run every host shares, which host runs which processes, and
how the hosts' routers reach each other.

A host is a machine, or a Linux network namespace standing in for one. It runs the
``world`` and the ``server`` (``runs``) and the robots of its id ranges (``robots =
"0-63"``). Every host has its own Zenoh router: the world is the router of its host
and ``listen``s for the others; the router of every other host ``connect``s to it. A
host's own processes reach their router over a Unix socket. See
deploy/three_hosts.toml and docs/deploy.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from protocol.scenario import Scenario, load_fault_plan, load_scenario, read_toml
from protocol.timing import Clock

ROLES = ("world", "server", "robots")
TOPOLOGIES = ("router", "direct")  # a router per host; or every client straight to the world's


class DeploymentError(ValueError):
    """The deployment file is invalid; the message names the entry."""


@dataclass(frozen=True)
class Host:
    name: str
    runs: tuple[str, ...] = ()  # world and/or server
    robots: str = ""  # id ranges: "0-3,8", "4-" (to the last robot)
    netns: str | None = None
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    link: str | None = None  # the host's network device (partitions and packet loss act on it)
    names: tuple[str, ...] = ()  # DNS names and addresses for its certificate

    def robot_ids(self, count: int) -> list[int]:
        return parse_ranges(self.robots, count, self.name)

    def address_names(self) -> list[str]:
        """Every name the host's certificate must carry: its own, and its endpoints' hosts."""
        found = list(self.names)
        for ep in (*self.listen,):
            hostpart = ep.split("/", 1)[1].rsplit(":", 1)[0].strip("[]")
            found.append(hostpart)
        return list(dict.fromkeys(found))


def parse_ranges(text: str, count: int, where: str) -> list[int]:
    """Robot ids from ``"0-3,8,10-"`` (an open end runs to robot ``count - 1``)."""
    ids: list[int] = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        lo, dash, hi = part.partition("-")
        try:
            a = int(lo)
            b = (int(hi) if hi else count - 1) if dash else a
        except ValueError:
            raise DeploymentError(f"{where}.robots: {part!r} is not a range like 0-63") from None
        if a < 0 or b < a:
            raise DeploymentError(f"{where}.robots: {part!r} is an empty or negative range")
        ids.extend(range(a, b + 1))
    return ids


@dataclass(frozen=True)
class Deployment:
    hosts: tuple[Host, ...] = field(default_factory=tuple)
    run: str = "forage"
    scenario_file: Path | None = None
    faults_file: Path | None = None
    clock: Clock = Clock.LOCKSTEP
    speed: float = 1.0
    certs: Path | None = None  # forage certs writes here: the CA, each host's certificate
    topology: str = "router"
    insecure: bool = False
    world_grace_s: float = 60.0  # how long robots and the server outlive an unreachable world
    run_root: Path | None = None  # each host's run directory is <run_root>/<run>

    def host(self, name: str) -> Host:
        for h in self.hosts:
            if h.name == name:
                return h
        raise DeploymentError(f"no host {name!r} in the deployment (hosts: {', '.join(h.name for h in self.hosts)})")

    def check_faults(self, scenario: Scenario) -> None:
        """The fault plan's host faults name hosts of this deployment, and a lost host is
        not the world's (the run is the world's clock)."""
        f = scenario.params.faults
        if f.host_down:
            self.host(f.host_down)
            if f.host_down == self.hub.name:
                raise DeploymentError(f"faults.host_down: {f.host_down!r} runs the world; a run cannot lose it")
        if f.partition_s > 0:
            self.partitioned_host(scenario)

    def partitioned_host(self, scenario: Scenario) -> str | None:
        """The host a partition cuts off: the one ``faults.partition_host`` names, or else
        the one host that runs robots (None: no partition in the fault plan)."""
        f = scenario.params.faults
        if f.partition_s <= 0:
            return None
        if f.partition_host:
            return self.host(f.partition_host).name
        robot_hosts = [h.name for h in self.hosts if h.robots]
        if len(robot_hosts) != 1:
            raise DeploymentError(f"faults.partition_s: robots run on {robot_hosts}; name one in faults.partition_host")
        return robot_hosts[0]

    def host_of(self, role: str) -> Host:
        return next(h for h in self.hosts if role in h.runs or (role == "robots" and h.robots))

    @property
    def hub(self) -> Host:
        """The world's host, whose router every other host's connects to."""
        return self.host_of("world")

    def scenario(self) -> Scenario:
        sc = load_scenario(self.scenario_file) if self.scenario_file else Scenario()
        if self.faults_file:
            sc = load_fault_plan(self.faults_file, sc)
        return sc

    def robot_hosts(self, count: int) -> dict[int, str]:
        """Each robot's host; every robot on exactly one."""
        owner: dict[int, str] = {}
        for h in self.hosts:
            for rid in h.robot_ids(count):
                if rid >= count:
                    raise DeploymentError(f"{h.name}.robots: robot {rid}, but the scenario has {count}")
                if rid in owner:
                    raise DeploymentError(f"robot {rid} is on two hosts: {owner[rid]} and {h.name}")
                owner[rid] = h.name
        missing = [r for r in range(count) if r not in owner]
        if missing:
            raise DeploymentError(f"robots {_ranges(missing)} are on no host")
        return owner

    def identities_of(self, host: Host, count: int) -> list[str]:
        """The identities of the processes a host runs (protocol.security)."""
        from protocol.security import identities

        return identities(host.robot_ids(count), tuple(r for r in ("world", "server") if r in host.runs))

    # -- the direct topology: one launcher starts every process -----------------------------
    def prefix(self, role: str) -> list[str]:
        """What the command of a process of ``role`` runs under (its namespace)."""
        ns = self.host_of(role).netns
        return ["ip", "netns", "exec", ns] if ns else []

    def endpoints(self, role: str) -> tuple[list[str], list[str]]:
        host = self.host_of(role)
        return list(host.listen), list(host.connect)


def _ranges(ids: list[int]) -> str:
    out, start = [], ids[0]
    for a, b in zip(ids, ids[1:] + [None]):
        if b != a + 1:
            out.append(f"{start}-{a}" if a != start else str(a))
            start = b
    return ",".join(out)


def _strings(h: dict, key: str, name: str) -> tuple[str, ...]:
    value = h.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise DeploymentError(f"{name}.{key}: expected a list of strings")
    return tuple(value)


def _host(i: int, h: dict) -> Host:
    name = h.get("name", f"hosts[{i}]")
    if not isinstance(name, str) or not name.replace("-", "").replace("_", "").isalnum():
        raise DeploymentError(f"hosts[{i}].name: letters, digits, '-' and '_' only")
    runs = _strings(h, "runs", name)
    robots = h.get("robots", "")
    if "robots" in runs:  # the robots role: every robot no other host takes
        runs, robots = tuple(r for r in runs if r != "robots"), robots or "0-"
    bad = [r for r in runs if r not in ROLES]
    if bad or not isinstance(robots, str) or not (runs or robots):
        raise DeploymentError(f'{name}.runs: expected some of world, server (and robots = "0-3"), got {runs}')
    for key in ("listen", "connect"):
        if not all("/" in e for e in _strings(h, key, name)):
            raise DeploymentError(f"{name}.{key}: endpoints look like tls/10.0.0.1:7447")
    return Host(
        name=name,
        runs=runs,
        robots=robots,
        netns=h.get("netns"),
        link=h.get("link"),
        listen=_strings(h, "listen", name),
        connect=_strings(h, "connect", name),
        names=_strings(h, "names", name),
    )


# every key a deployment file may have, and its TOML type (number: int or float)
TOP_KEYS = {"hosts": list, "run": dict}
RUN_KEYS = {
    "name": str,
    "scenario": str,
    "faults": str,
    "clock": str,
    "speed": "number",
    "certs": str,
    "topology": str,
    "insecure": bool,
    "world_grace_s": "number",
    "run_root": str,
}
HOST_KEYS = {
    "name": str,
    "runs": list,
    "robots": str,
    "netns": str,
    "link": str,
    "listen": list,
    "connect": list,
    "names": list,
}


def _keys(table: dict, schema: dict, where: str) -> None:
    """Unknown keys and keys of the wrong type, as a DeploymentError naming the key."""
    for key, value in table.items():
        kind = schema.get(key)
        name = f"{where}{key}"
        if kind is None:
            raise DeploymentError(f"{name}: unknown key (known: {', '.join(sorted(schema))})")
        if kind == "number":
            if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
                raise DeploymentError(f"{name}: expected a number above 0, got {value!r}")
        elif not isinstance(value, kind):
            what = {str: "text", bool: "true or false", list: "a list", dict: "a table"}[kind]
            raise DeploymentError(f"{name}: expected {what}, got {value!r}")


def load_deployment(path: str | Path) -> Deployment:
    """A deployment file, every key checked: an error names the file and the key."""
    path = Path(path)
    data = read_toml(path, "deployment file", DeploymentError)
    try:
        _keys(data, TOP_KEYS, "")
        _keys(data.get("run", {}), RUN_KEYS, "run.")
        for i, h in enumerate(data.get("hosts", [])):
            if not isinstance(h, dict):
                raise DeploymentError(f"hosts[{i}]: expected a table ([[hosts]])")
            _keys(h, HOST_KEYS, f"hosts[{i}].")
        return _deployment(data, path)
    except DeploymentError as exc:
        raise DeploymentError(f"deployment file {path}: {exc}") from None


def _deployment(data: dict, path: Path) -> Deployment:
    hosts = tuple(_host(i, h) for i, h in enumerate(data.get("hosts", [])))
    if len({h.name for h in hosts}) != len(hosts):
        raise DeploymentError("hosts: two hosts have the same name")
    for role in ("world", "server"):
        owners = [h.name for h in hosts if role in h.runs]
        if len(owners) != 1:
            raise DeploymentError(f"{role}: must run on exactly one host, found {owners or 'none'}")
    run = data.get("run", {})
    here = path.parent

    def file(key: str) -> Path | None:
        return here / run[key] if run.get(key) else None

    topology = run.get("topology", "router")
    if topology not in TOPOLOGIES:
        raise DeploymentError(f"run.topology: one of {', '.join(TOPOLOGIES)}, got {topology!r}")
    try:
        clock = Clock(run.get("clock", "lockstep"))
    except ValueError:
        raise DeploymentError(f"run.clock: lockstep or paced, got {run.get('clock')!r}") from None
    dep = Deployment(
        hosts=hosts,
        run=str(run.get("name", "forage")),
        scenario_file=file("scenario"),
        faults_file=file("faults"),
        clock=clock,
        speed=float(run.get("speed", 1.0)),
        certs=file("certs") or here / "certs",
        topology=topology,
        insecure=bool(run.get("insecure", False)),
        world_grace_s=float(run.get("world_grace_s", 60.0)),
        run_root=Path(run["run_root"]) if run.get("run_root") else None,
    )
    _check(dep)
    return dep


def _check(dep: Deployment) -> None:
    if not dep.run.replace("-", "").replace("_", "").isalnum():
        raise DeploymentError("run.name: letters, digits, '-' and '_' only")
    if not dep.hub.listen:
        raise DeploymentError(f"{dep.hub.name}.listen: the world's router needs an endpoint to listen on")
    for h in dep.hosts:
        if h is not dep.hub and not h.connect:
            raise DeploymentError(f"{h.name}.connect: needs the world's router's endpoint")
