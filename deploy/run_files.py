"""The run directory and the files the launcher writes in it before any process starts:
the scenario and the controller's record fields, every identity's credentials and the
router's dictionary, a host router's access rules and TLS section, and connect.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from deploy.host_plan import HostPlan
from protocol import security
from protocol.scenario import Scenario

# a --run-dir used before keeps the last run's files: not this run's count, time,
# endpoint, store, results or end (its logs are written anew)
PREVIOUS_RUN_FILES = (
    "progress.json",
    "record.json",
    "world.json",
    "server.json",
    "server.sqlite",
    "server.sqlite-wal",
    "server.sqlite-shm",
    "connect.json",
)


class RunFiles:
    def __init__(self, run_dir: Path, run: str, scenario: Scenario, controller_fields: dict[str, Any]):
        self.dir, self.run = run_dir, run
        security.write_private(run_dir / "scenario.json", json.dumps(scenario.to_dict()))
        # what the record says of the controller, resolved here: the world builds no brain
        security.write_private(run_dir / "controller.json", json.dumps(controller_fields))
        self.users_file = run_dir / "users.txt"  # the router's dictionary
        self.observer_file = run_dir / "observer.credentials"  # for forage dash and others
        # how an outside client finds this run (no secret in it: a path to one); written
        # once the run listens, so a client that finds it can connect
        self.connect_file = run_dir / "connect.json"
        self.acl_file: Path | None = None
        self.tls_file: Path | None = None
        self.credentials: dict[str, security.Credentials] = {}

    def write_credentials(self, identities: list[str], host: HostPlan | None) -> None:
        """A fresh secret for each identity, the router's dictionary (with the other
        hosts' routers' logins, on the hub) and the observer's credentials."""
        self.credentials = security.new_credentials(identities)
        routers = host.files.routers.read_text() if host and host.hub and host.files else ""
        security.write_dictionary(self.users_file, self.credentials, routers)
        security.write_private(self.observer_file, self.credentials[security.OBSERVER].line() + "\n")

    def write_router_config(self, host: HostPlan, insecure: bool) -> None:
        """The host's router's access rules and TLS section, as files its command names."""
        if not insecure:
            acl = security.access_control(f"swarm/{self.run}", list(self.credentials), host.name, host.remote)
            self.acl_file = self.dir / "acl.json"
            security.write_private(self.acl_file, json.dumps(acl))
        if host.files is not None:
            self.tls_file = self.dir / "tls.json"
            security.write_private(self.tls_file, json.dumps(host.files.tls(listen=host.hub)))

    def router_options(self, insecure: bool, host: HostPlan | None) -> list[str]:
        opts = [] if insecure else ["--users", str(self.users_file)]
        if host is not None:
            opts += ["--acl", str(self.acl_file)] if self.acl_file else []
            opts += ["--tls", str(self.tls_file)] if self.tls_file else []
        return opts

    def clear_previous(self) -> None:
        for old in PREVIOUS_RUN_FILES:
            (self.dir / old).unlink(missing_ok=True)
        for old in self.dir.glob("robot-*.json"):
            old.unlink(missing_ok=True)

    def progress(self, field: str) -> float | None:
        """One field of the world's progress file (None while it is not there)."""
        try:
            return float(json.loads((self.dir / "progress.json").read_text())[field])
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def write_connect(self, info: dict[str, Any]) -> None:
        security.write_private(self.connect_file, json.dumps(info, indent=1) + "\n")
