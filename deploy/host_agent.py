"""``forage host``: one host's agent. It starts and supervises what the deployment file
gives its host (the world, the server, its robots, and its router where the world is
not), makes the per-run credentials of its own processes, and reports its process
table on ``launcher/procs/<host>``. The world's host writes the run record, with each
robot's host as that robot's agent reported it.

Everything an agent needs comes from the deployment file and the files it names, so
any process manager can start it (docs/deploy.md has a systemd unit).
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

from deploy.deployment import Deployment
from deploy.host_plan import plan_host
from deploy.launcher import Launcher
from deploy.run import run_deployment
from deploy.run_dirs import new_run_dir
from protocol import codec
from protocol.keys import Keys
from protocol.security import LAUNCHER, write_private
from protocol.timing import PROCS_PERIOD_S


class HostAgent:
    def __init__(
        self,
        deployment: Deployment,
        host: str,
        run_dir: str | None = None,
        insecure: bool = False,
        restart: bool = False,
        mem_mib: int | None = None,
    ):
        self.deployment = deployment
        self.scenario = deployment.scenario()
        self.plan = plan_host(deployment, host, self.scenario, insecure)
        if run_dir is None and deployment.run_root is not None:
            run_dir = str(deployment.run_root / deployment.run / host)
        self.launcher = Launcher(
            self.scenario,
            clock=deployment.clock,
            speed=deployment.speed,
            restart=restart,
            run_dir=run_dir or str(new_run_dir()),
            mem_mib=mem_mib,
            insecure=insecure or deployment.insecure,
            host=self.plan,
            run=deployment.run,
            world_grace_s=deployment.world_grace_s,
        )
        self.launcher.agent.attach(self._attach, self._count_up)
        self.keys = Keys(deployment.run)
        self.lock = threading.Lock()
        self.reports: dict[str, dict[str, Any]] = {}  # each other host's newest process table
        self.rejected = 0  # process tables that failed their schema
        self.alive: set[int] = set()  # robots whose liveliness token is up
        self.session = self.pub = None
        self.subs: list = []
        self.last_procs = 0.0
        self.events_seen = 0

    @property
    def dir(self) -> Path:
        return self.launcher.dir

    # -- the agent's own session, to its host's router ---------------------------------
    def _attach(self, launcher: Launcher) -> None:
        import zenoh

        from protocol.session import config, direct

        cfg = config("client", connect=[launcher.local_endpoint], auth=launcher.own_credentials(LAUNCHER))
        deadline = time.monotonic() + 60.0
        while True:  # the router is starting
            try:
                self.session = zenoh.open(cfg)
                break
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{self.plan.name}: cannot reach this host's router") from None
                time.sleep(0.1)
        s = self.session
        self.pub = s.declare_publisher(self.keys.procs(self.plan.name))
        self.subs = [
            s.declare_subscriber(self.keys.procs_all, direct(self._on_procs)),
            s.declare_subscriber(self.keys.telemetry, direct(self._on_telemetry)),
            s.liveliness().declare_subscriber(self.keys.alive_robots, direct(self._on_alive), history=True),
        ]

    def _on_procs(self, sample) -> None:
        host = self.keys.host_of(sample.key_expr)
        try:
            msg = codec.decode("procs", sample.payload.to_bytes())
        except codec.ProtocolError:
            self.rejected += 1
            return
        with self.lock:
            self.reports[host] = msg["procs"]

    def _on_telemetry(self, sample) -> None:
        if self.launcher.world is not None:
            return
        try:
            msg = codec.decode("telemetry", sample.payload.to_bytes())
        except codec.ProtocolError:
            return
        self.launcher.agent.heard(msg["time_s"], bool(msg.get("done")))

    def _on_alive(self, sample) -> None:
        import zenoh

        try:
            rid = self.keys.robot_of(str(sample.key_expr))
        except (ValueError, IndexError):
            return
        with self.lock:
            (self.alive.discard if sample.kind == zenoh.SampleKind.DELETE else self.alive.add)(rid)

    def _count_up(self) -> int:
        with self.lock:
            return len(self.alive & set(self.plan.robot_ids))

    def tick(self, launcher: Launcher) -> None:
        now = time.monotonic()
        if self.pub is not None and now - self.last_procs >= PROCS_PERIOD_S:
            self.publish_procs()
            self.last_procs = now

    def publish_procs(self) -> None:
        mib = 1024 * 1024
        la = self.launcher
        robots = {str(rid): [c.pid, round(la.rss.get(c.name, 0) / mib, 1)] for rid, c in la.robots.items()}
        events = [what for _, what in la.events[self.events_seen :]][-256:]
        self.events_seen = len(la.events)
        self.pub.put(codec.encode("procs", {"procs": {"robots": robots, "events": events}}))

    # -- the run ---------------------------------------------------------------------
    def robot_hosts(self) -> dict[str, str]:
        """Each robot's host, as the agent that runs it reports (this one's own, directly)."""
        hosts = {str(rid): self.plan.name for rid in self.launcher.robots}
        with self.lock:
            for host, table in self.reports.items():
                if host == self.plan.name:
                    continue
                for rid in table.get("robots", {}):
                    hosts.setdefault(rid, host)
        return dict(sorted(hosts.items(), key=lambda kv: int(kv[0])))

    def run(self) -> dict[str, Any]:
        try:
            record = run_deployment(self.launcher, on_tick=self.tick)
        finally:
            self.close()
        if self.launcher.world is not None:
            record["robot_hosts"] = self.robot_hosts()
            record["procs_rejected"] = self.rejected
        out = self.dir / ("record.json" if self.launcher.world is not None else "host.json")
        write_private(out, json.dumps(record, indent=1) + "\n")
        return record

    def close(self) -> None:
        from protocol.session import undeclare

        undeclare(*self.subs, self.pub)
        if self.session is not None:
            self.session.close()
            self.session = None
