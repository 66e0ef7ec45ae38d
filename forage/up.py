"""``forage up``: a local multi-process deployment (world, server, N robots) over Zenoh."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from deploy.launcher import ROBOT_NICE, Launcher
from deploy.run import RunInterrupted, run_deployment
from forage.options import MIN_MEM_MIB, above, new_file, scenario_from_args
from protocol.timing import LOCKSTEP_DEADLINE_S, Clock

MAX_NICE = 19  # the lowest priority Unix has: a larger step would be clamped to it without a word


def add_up_options(up: argparse.ArgumentParser) -> None:
    up.add_argument(
        "--clock",
        type=Clock,
        choices=list(Clock),
        default=Clock.LOCKSTEP,
        help="lockstep: the world waits for every woken brain; paced: K x real time",
    )
    up.add_argument("--speed", type=above(0), default=1.0, help="paced: K x real time")
    up.add_argument(
        "--deadline",
        type=above(0),
        default=LOCKSTEP_DEADLINE_S,
        help="lockstep: wall seconds a woken brain may take before it is stalled",
    )
    up.add_argument("--restart", action="store_true", help="restart crashed robots")
    up.add_argument(
        "--mem-mib",
        type=above(MIN_MEM_MIB, int, inclusive=True, unit=" MiB (a robot reserves about 120 MiB for its threads)"),
        default=None,
        help="each robot's RLIMIT_DATA cap (default: none)",
    )
    up.add_argument(
        "--robot-nice",
        type=above(0, int, inclusive=True, most=MAX_NICE),
        default=ROBOT_NICE,
        metavar="N",
        help="robots' CPU priority N steps below the world's and server's (0: the same)",
    )
    up.add_argument("--run-dir", help="where logs, the SQLite store and results go")
    up.add_argument("--deploy", metavar="FILE", help="deployment file: hosts (or network namespaces) and endpoints")
    up.add_argument("--no-dash", action="store_true", help="print progress lines instead")
    up.add_argument("--json", action="store_true", help="print exactly one JSON run record")
    up.add_argument("--trace", metavar="FILE", type=new_file, help="record telemetry and grid for replay")
    up.add_argument("--series", metavar="FILE", type=new_file, help="write the measures over time (world.sample_s)")
    up.add_argument("--faults", metavar="FILE", help="fault plan: a [faults] table of faults.*")
    up.add_argument(
        "--insecure",
        action="store_true",
        help="no authentication and no access rules: any process that reaches "
        "the port may end the run or steer a robot",
    )


def add_up_command(sub, add_scenario_options) -> None:
    up = sub.add_parser("up", help="run a local multi-process deployment over Zenoh")
    add_scenario_options(up)
    add_up_options(up)
    up.set_defaults(func=cmd_up)


def cmd_up(args: argparse.Namespace) -> int:
    from deploy.deployment import DeploymentError, load_deployment
    from protocol.scenario import load_fault_plan

    scenario = scenario_from_args(args)
    if args.faults:
        scenario = load_fault_plan(args.faults, scenario)
    needs_samples("forage up", args, scenario)
    try:
        deployment = load_deployment(args.deploy) if args.deploy else None
    except DeploymentError as exc:
        print(f"forage up: {exc}", file=sys.stderr)
        return 2
    if deployment is not None and deployment.topology == "router":
        from forage.hosts import up_hosts

        got = up_hosts(args.deploy, deployment, args.run_dir, args.insecure)
        if isinstance(got, int):
            return got
        print_record(got, args.json)
        return 0
    from deploy.run_dirs import RunDirError

    try:
        launcher = _launcher(args, scenario, deployment)
    except RunDirError as exc:
        print(f"forage up: {exc}", file=sys.stderr)
        return 2
    announce(launcher)
    from deploy.monitor import Monitor

    # the monitor is a client here, outside any namespace of a deployment
    watch = deployment is None
    dash = watch and not args.no_dash and not args.json and sys.stdout.isatty()
    monitor = Monitor(launcher, dash=dash, trace=args.trace, quiet=args.json)
    code = 0
    try:
        with monitor.screen():
            record = run_deployment(launcher, on_tick=monitor if watch else None)
        monitor.finish(record)
    except RuntimeError as exc:
        print(f"forage up: {exc}", file=sys.stderr)
        return 1
    except RunInterrupted as stop:
        record, code = stop.record, 130
        monitor.finish(record, wait=False)
    finally:
        monitor.close()
    wrote_series(args, record)
    print_record(record, args.json)
    code = code or said_brain_faults("forage up", record)
    if code == 130:
        print(
            f"forage up: interrupted at t = {record['sim_time_s']:,.0f} s (simulated), "
            f"{record['collected']}/{record['resources']} collected by then; "
            f"the record so far: {launcher.dir / 'record.json'}",
            file=sys.stderr,
        )
    elif not args.json:
        print(f"logs, store and record: {launcher.dir}", file=sys.stderr)
    return code


def needs_samples(command: str, args: argparse.Namespace, scenario) -> None:
    """--series wants samples: refused at the door if the scenario takes none."""
    if getattr(args, "series", None) and not scenario.params.world.sample_s > 0:
        from protocol.scenario import ScenarioError

        raise ScenarioError(f"{command} --series: the scenario takes no samples; set world.sample_s (e.g. 30)")


def wrote_series(args: argparse.Namespace, record: dict[str, Any]) -> None:
    if getattr(args, "series", None) and record.get("series"):
        from experiments import measures

        measures.write(record, args.series)


def said_brain_faults(command: str, record: dict[str, Any]) -> int:
    """A run in which a brain failed: one line for each on stderr (naming the robot and
    the cause), and exit 1; else 0."""
    faults = record.get("brain_faults", [])
    if record.get("world_fault"):
        print(f"{command}: {record['ended_by']}", file=sys.stderr)
        return 1
    if not faults:
        return 0
    f, others = faults[0], sorted({g["robot"] for g in faults[1:]})
    more = f" (and robot{'s' if len(others) > 1 else ''} {', '.join(map(str, others))}: the record's brain_faults)"
    line = f"robot {f['robot']}'s brain failed at tick {f['tick']}: {f['kind']}: {f['cause']}"
    print(f"{command}: {line}{more if others else ''}", file=sys.stderr)
    return 1


def print_record(record: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(record))
        return
    from rich.console import Console

    from dashboard.render import render_summary

    Console().print(render_summary(record))


INSECURE_WARNING = (
    "forage up: WARNING: --insecure: no authentication, no access rules. Any process that "
    "can reach {endpoint} can end this run, steer its robots and alter its results."
)


def announce(launcher: Launcher) -> None:
    """Where an outside client finds the run (stderr: with --json stdout is the record)."""
    info = launcher.connect_info()
    if launcher.insecure:
        print(INSECURE_WARNING.format(endpoint=info["endpoint"]), file=sys.stderr)
    creds = info["credentials"] or "none (--insecure)"
    print(
        f"forage up: run {info['run']} at {info['endpoint']}; observer credentials: {creds}; "
        f"all of it in {launcher.connect_file}",
        file=sys.stderr,
        flush=True,
    )


def _launcher(args: argparse.Namespace, scenario, deployment) -> Launcher:
    return Launcher(
        scenario,
        clock=args.clock,
        speed=args.speed,
        restart=args.restart,
        run_dir=args.run_dir,
        mem_mib=args.mem_mib,
        deadline_s=args.deadline,
        deployment=deployment,
        robot_nice=args.robot_nice,
        insecure=args.insecure,
        frames_by_sim_time=bool(args.trace),
    )
