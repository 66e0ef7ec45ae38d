"""``forage host`` (one host's agent), ``forage certs`` (the deployment's certificates),
and ``forage up --deploy`` on one machine (each host's agent in its namespace)."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from forage.options import MIN_MEM_MIB, above


def add_host_commands(sub) -> None:
    host = sub.add_parser("host", help="run one host's share of a deployment (its agent)")
    host.add_argument("--deploy", required=True, metavar="FILE", help="the deployment file")
    host.add_argument("--host", required=True, metavar="NAME", help="which of its hosts this is")
    host.add_argument("--run-dir", help="where this host's logs and results go")
    host.add_argument("--restart", action="store_true", help="restart crashed robots")
    host.add_argument(
        "--mem-mib",
        type=above(MIN_MEM_MIB, int, inclusive=True, unit=" MiB"),
        default=None,
        help="each robot's RLIMIT_DATA cap",
    )
    host.add_argument("--json", action="store_true", help="print exactly one JSON record")
    host.add_argument(
        "--insecure", action="store_true", help="plain TCP between hosts, no certificates, no access rules"
    )
    host.set_defaults(func=cmd_host)
    certs = sub.add_parser("certs", help="make the deployment's CA and one certificate per host")
    certs.add_argument("--deploy", required=True, metavar="FILE")
    certs.add_argument("--ca-cert", metavar="PEM", help="sign with this CA instead of a new one")
    certs.add_argument("--ca-key", metavar="PEM", help="its private key (unencrypted PEM)")
    certs.add_argument(
        "--force", action="store_true", help="replace the CA that is there, and reissue every host's files"
    )
    certs.set_defaults(func=cmd_certs)


def cmd_certs(args: argparse.Namespace) -> int:
    from deploy.certs import make_certs
    from deploy.deployment import DeploymentError, load_deployment

    if bool(args.ca_cert) != bool(args.ca_key):
        print("forage certs: --ca-cert and --ca-key go together", file=sys.stderr)
        return 2
    try:
        deployment = load_deployment(args.deploy)
        done = make_certs(deployment, args.ca_cert, args.ca_key, args.force)
    except DeploymentError as exc:
        print(f"forage certs: {exc}", file=sys.stderr)
        return 2
    where = deployment.certs
    if not done.written:
        print(f"forage certs: nothing to write: every host's files are in {where} ({len(done.kept)} kept)")
        return 0
    new = sorted({p.stem for p in done.written if p.suffix == ".pem" and p.stem != "ca"})
    gone = sorted({p.stem for p in done.removed})
    dropped = f"; removed, of hosts no longer in the file: {', '.join(gone)}" if gone else ""
    print(
        f"forage certs: {len(done.written)} files written in {where}, {len(done.kept)} kept"
        f" (new: {', '.join(new) or 'none'}{dropped}; see docs/deploy.md for which host needs which)"
    )
    return 0


def cmd_host(args: argparse.Namespace) -> int:
    from deploy.deployment import DeploymentError, load_deployment
    from deploy.host_agent import HostAgent
    from deploy.run_dirs import RunDirError

    try:
        agent = HostAgent(
            load_deployment(args.deploy),
            args.host,
            run_dir=args.run_dir,
            insecure=args.insecure,
            restart=args.restart,
            mem_mib=args.mem_mib,
        )
    except (DeploymentError, RunDirError) as exc:
        print(f"forage host: {exc}", file=sys.stderr)
        return 2
    print(f"forage host {args.host}: run {agent.deployment.run}, directory {agent.dir}", file=sys.stderr, flush=True)
    try:
        record = agent.run()
    except RuntimeError as exc:
        print(f"forage host {args.host}: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(record))
    elif agent.launcher.world is not None:
        from rich.console import Console

        from dashboard.render import render_summary

        Console().print(render_summary(record))
    return 0


def _plans_hold(deployment, insecure: bool) -> bool:
    """Every host's plan, before anything starts: a missing certificate, say, is said here."""
    from deploy.deployment import DeploymentError
    from deploy.host_plan import plan_host

    try:
        scenario = deployment.scenario()
        for host in deployment.hosts:
            plan_host(deployment, host.name, scenario, insecure)
    except DeploymentError as exc:
        print(f"forage up: {exc}", file=sys.stderr)
        return False
    return True


def up_hosts(deployment_file: str, deployment, run_dir: str | None, insecure: bool) -> dict | int:
    """``forage up --deploy`` with a router per host: every host's agent, each in its
    host's namespace, started here and waited for. The world's host's record, or an
    exit code."""
    from deploy.run_dirs import RunDirError, given_run_dir, new_run_dir

    if not _plans_hold(deployment, insecure):
        return 2
    try:
        root = given_run_dir(Path(run_dir)) if run_dir else new_run_dir()
    except RunDirError as exc:
        print(f"forage up: {exc}", file=sys.stderr)
        return 2
    agents = _start_agents(deployment_file, deployment, root, insecure)
    hub = next(p for h, p in agents if h is deployment.hub)
    names = ", ".join(h.name for h, _ in agents)
    print(f"forage up: {len(agents)} hosts' agents started ({names}); their logs in {root}", file=sys.stderr)
    try:
        _follow(hub, root / deployment.hub.name / "progress.json")
        out, _ = hub.communicate()
        for _, proc in agents:
            proc.wait(timeout=120)
    except (KeyboardInterrupt, subprocess.TimeoutExpired):
        for _, proc in agents:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for _, proc in agents:
            proc.wait()
        return 130
    if hub.returncode != 0:
        print(f"forage up: the world's host failed; see {root}/{deployment.hub.name}.agent.log", file=sys.stderr)
        return 1
    from protocol.security import write_private

    print(f"logs, store and records: {root}", file=sys.stderr)
    record = _audited(json.loads(out), root, [root / h.name for h in deployment.hosts])
    # the record printed is the one on disk: in the run's directory, and in place of the
    # world's host's own (which saw only that host's robots)
    for path in (root / "record.json", root / deployment.hub.name / "record.json"):
        write_private(path, json.dumps(record, indent=1) + "\n")
    return record


PROGRESS_EVERY_S = 2.0


def _follow(hub: subprocess.Popen, progress: Path) -> None:
    """Until the world's host's agent ends: a line on stderr whenever the world's progress
    file says something new (the swarm coming up, then the clock and the deliveries)."""
    said = None
    while hub.poll() is None:
        try:
            p = json.loads(progress.read_text())
        except (OSError, ValueError):
            p = None
        line = _progress_line(p) if isinstance(p, dict) else None
        if line and line != said:
            print(f"forage up: {line}", file=sys.stderr, flush=True)
            said = line
        time.sleep(PROGRESS_EVERY_S)


def _progress_line(p: dict) -> str | None:
    if "robots_up" in p:
        return f"{p['robots_up']} robots up, server {'up' if p.get('server_up') else 'not up yet'}"
    if "time_s" in p and "delivered" in p:
        return f"t = {p['time_s']:,.0f} s (simulated), {p['delivered']} delivered" + ("; done" if p.get("done") else "")
    return None


def _start_agents(deployment_file: str, deployment, root: Path, insecure: bool) -> list:
    """Every host's agent, in its namespace, each with its own private run directory."""
    from deploy.run_dirs import PRIVATE_UMASK
    from protocol.security import open_private

    agents = []
    for host in deployment.hosts:
        argv = [sys.executable, "-m", "forage", "host", "--deploy", str(deployment_file), "--host", host.name]
        argv += ["--run-dir", str(root / host.name), "--json", *(["--insecure"] if insecure else [])]
        if host.netns:
            argv = ["ip", "netns", "exec", host.netns, *argv]
        (root / host.name).mkdir(mode=0o700, exist_ok=True)
        log = open_private(root / f"{host.name}.agent.log", "wb")
        out = subprocess.PIPE if host is deployment.hub else log
        proc = subprocess.Popen(argv, stdout=out, stderr=log, start_new_session=True, umask=PRIVATE_UMASK)
        agents.append((host, proc))
        log.close()
        time.sleep(0.2 if host is deployment.hub else 0.0)
    return agents


def _audited(record: dict, root: Path, host_dirs: list[Path]) -> dict:
    """The run's audit against every host's robot result files (the world's host sees only
    its own) and the store wherever the server ran."""
    from deploy.store_audit import audit, brain_faults, robot_counters, robot_reports

    reports = robot_reports(*host_dirs)
    record["robot_counters"] = robot_counters(reports)  # every host's robots, not the world's host's
    if faults := brain_faults(reports):
        record["brain_faults"] = faults
    stores = sorted(root.glob("*/server.sqlite"))
    if stores and isinstance(record.get("audit"), dict):
        server = {"audit": record["audit"]["grid"]}
        record["audit"] = audit(stores[0], record.get("bound_boots", []), server, reports)
        record.setdefault("server", {})["audit"] = record["audit"]["ok"]
    return record
