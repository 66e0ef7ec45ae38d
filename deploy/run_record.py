"""The record of what the launcher ran: its processes' table, and the run's record put
together from the files the processes wrote (the world's, the server's, each robot's)
and the SQLite store, audited against each other."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from deploy.children import Children
from deploy.store_audit import audit, brain_faults, robot_counters, robot_reports, stored_totals
from deploy.supervisor import ROUTER, SERVER, StartGate, Supervisor, robot_of

MIB = 1024 * 1024


def processes(
    host: str, children: Children, supervisor: Supervisor, gate: StartGate, monitor_failures: list[str]
) -> dict[str, Any]:
    """One launcher's processes: robots, pids, restarts, start gate, memory."""
    robots = list(children.robots.values())
    world = children.world
    return {
        "host": host,
        "robots": len(robots),
        "robot_ids": list(children.robots),
        "robot_pids_seen": sorted({c.pid for c in robots if c.pid} | children.pids_seen),
        "robot_restarts": sum(n for name, n in supervisor.restarts.items() if robot_of(name) is not None),
        "server_restarts": supervisor.restarts[SERVER],
        "router_restarts": supervisor.restarts[ROUTER],
        "robot_starts_held": gate.held,  # until fewer than starting_max were coming up
        "robot_starts_stalled": gate.stalled,  # started after STARTING_STALL_S anyway
        "memory_errors": supervisor.memory_errors,
        "robot_peak_uss_mib": [round(c.peak_uss / MIB, 2) for c in robots],
        "robot_peak_rss_mib": [round(c.peak_rss / MIB, 2) for c in robots],
        "world_peak_rss_mib": round(world.peak_rss / MIB, 2) if world else None,
        "monitor_failures": monitor_failures,
        "killed_at_stop": list(children.killed_at_stop),
    }


def run_record(run_dir: Path, run: str, procs: dict[str, Any], insecure: bool) -> dict[str, Any]:
    """The world's record, with the server's, the store's totals, the audit of the
    store against the robots' own result files, and their summed counters."""
    world = json.loads((run_dir / "world.json").read_text())
    server_file = run_dir / "server.json"
    server = json.loads(server_file.read_text()) if server_file.exists() else {}
    world["processes"] = procs
    reports = robot_reports(run_dir)
    world["audit"] = audit(run_dir / "server.sqlite", world.get("bound_boots", []), server, reports)
    server["audit"] = world["audit"]["ok"]
    world["server"] = server
    world["store"] = stored_totals(run_dir / "server.sqlite")
    world["run"] = run
    world["security"] = {"authentication": not insecure, "access_control": not insecure}
    world["robot_counters"] = robot_counters(reports)
    if faults := brain_faults(reports):  # only then, as in process
        world["brain_faults"] = faults
    return world


def host_record(run_dir: Path, run: str, host: str, procs: dict[str, Any]) -> dict[str, Any]:
    """A host without the world: what its launcher saw (the world's host has the run's record)."""
    return {"run": run, "host": host, "processes": procs, "robot_counters": robot_counters(robot_reports(run_dir))}
