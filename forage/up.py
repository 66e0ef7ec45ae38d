"""``forage up``: a local multi-process deployment (world, server, N robots) over Zenoh."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from dashboard.state import REPLAY_SPEED
from deploy.launcher import ROBOT_NICE, Launcher
from deploy.run import RunInterrupted, run_deployment
from forage.options import MIN_MEM_MIB, above, endpoint, new_file, scenario_from_args
from protocol.timing import LOCKSTEP_DEADLINE_S, Clock

MAX_NICE = 19  # the lowest priority Unix has: a larger step would be clamped to it without a word
CUT_OFF = "{} bytes of a frame left: the run it recorded went on"
MAX_DPI = 1200  # a 10 x 8 inch picture at 1,200 dpi is already about 450 MB of pixels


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


def said_brain_faults(command: str, record: dict[str, Any]) -> int:
    """A run in which a brain failed: one line for each on stderr (naming the robot and
    the cause), and exit 1; else 0."""
    faults = record.get("brain_faults", [])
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


def add_dash_commands(sub) -> None:
    dash = sub.add_parser("dash", help="attach the dashboard to a running deployment")
    dash.add_argument(
        "--run-dir",
        metavar="DIR",
        help="the run's directory: its connect.json gives run, endpoint and the observer's credentials",
    )
    dash.add_argument("--run", help="the run name (forage up prints it)")
    dash.add_argument(
        "--connect",
        action="append",
        default=[],
        type=endpoint,
        metavar="ENDPOINT",
        help="a router of the run, e.g. tcp/127.0.0.1:7447",
    )
    dash.add_argument(
        "--credentials", metavar="FILE", help="observer credentials (user:password), else the run directory's"
    )
    dash.set_defaults(func=cmd_dash)
    replay = sub.add_parser("replay", help="play a trace recorded with forage up --trace")
    replay.add_argument("trace")
    replay.add_argument(
        "--speed", type=above(0), default=REPLAY_SPEED, help="simulated seconds a second (+ and - change it)"
    )
    replay.set_defaults(func=cmd_replay)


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


def cmd_dash(args: argparse.Namespace) -> int:
    import zenoh

    from dashboard.live import NoTelemetry, attach
    from deploy.run_dirs import ConnectError, check_credentials_file, read_connect, read_run_scenario
    from protocol.security import CredentialsError, read_credentials
    from protocol.session import config

    info = {}
    try:
        if args.run_dir:
            info = read_connect(Path(args.run_dir) / "connect.json")
        run = args.run or info.get("run")
        connect = args.connect or ([info["endpoint"]] if info.get("endpoint") else [])
        if not run or not connect:
            print("forage dash: give --run-dir DIR, or --run and --connect", file=sys.stderr)
            return 2
        creds_path = args.credentials or info.get("credentials")
        if creds_path:
            check_credentials_file(Path(creds_path))
        creds = read_credentials(creds_path) if creds_path else None
    except (ConnectError, CredentialsError) as exc:
        print(f"forage dash: {exc}", file=sys.stderr)
        return 2
    run_dir = Path(args.run_dir) if args.run_dir else None
    if run_dir is not None and (run_dir / "record.json").exists():
        print(f"forage dash: run {run} has finished; its record: {run_dir / 'record.json'}", file=sys.stderr)
        return 1
    if not _listens_soon(connect):
        print(f"forage dash: nothing listens at {', '.join(connect)}: run {run} is not running", file=sys.stderr)
        return 1
    try:
        session = zenoh.open(config("client", connect=connect, auth=creds))
    except zenoh.ZError:
        why = "are the credentials right?" if creds else "does the run need credentials?"
        print(f"forage dash: cannot connect to {', '.join(connect)}: {why}", file=sys.stderr)
        return 1
    with session:
        try:
            state = attach(session, run, scenario=read_run_scenario(run_dir) if run_dir else None)
        except NoTelemetry as exc:
            print(f"forage dash: {exc} (forage up prints it)", file=sys.stderr)
            return 1
    _the_end(state, run_dir)
    return 0


def _listens_soon(connect: list[str], wait_s: float = 3.0) -> bool:
    """Whether one of the endpoints accepts connections within ``wait_s`` (a deployment's
    world, in its own namespace, may not listen yet when its connect.json appears)."""
    deadline = time.monotonic() + wait_s
    while not any(_listening(e) for e in connect):
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.2)
    return True


def _listening(endpoint: str) -> bool:
    """Whether something accepts connections at a tcp/tls endpoint (others: assume so)."""
    import socket

    proto, _, where = endpoint.partition("/")
    host, _, port = where.rpartition(":")
    if proto not in ("tcp", "tls") or not port.isdigit():
        return True
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=2.0):
            return True
    except OSError:
        return False


def _the_end(state, run_dir: Path | None) -> None:
    """After the run's end: its summary (the record's, once the launcher has written it)."""

    from rich.console import Console

    from dashboard.render import render_summary

    if not state.done:
        return  # q: the run goes on
    record = None
    for _ in range(50) if run_dir is not None else ():
        if (run_dir / "record.json").exists():
            try:
                record = json.loads((run_dir / "record.json").read_text())
                break
            except ValueError:  # being written
                pass
        time.sleep(0.2)
    if record is not None:
        Console().print(render_summary(record))
    else:
        t = state.telemetry
        print(f"run {state.run} finished: {t['delivered']}/{t['total']} delivered at t = {t['time_s']:,.1f} s")


def cmd_replay(args: argparse.Namespace) -> int:
    from dashboard.replay import TraceError, replay

    cut_off: list[int] = []
    try:
        state = replay(args.trace, args.speed, cut_off=cut_off)
    except TraceError as exc:
        print(f"forage replay: {exc}", file=sys.stderr)
        return 2
    if cut_off:
        t = state.telemetry.get("time_s", 0) if state.telemetry else 0
        print(f"forage replay: {args.trace}: cut off after t = {t:,.0f} s ({CUT_OFF.format(cut_off[0])})")
        return 1
    return 0


def add_plot_command(sub) -> None:
    plot = sub.add_parser("plot", help="a picture (PNG) and a film (GIF, or MP4 with ffmpeg) of a recorded trace")
    plot.add_argument("trace", help="a trace of forage up --trace")
    plot.add_argument("--out", type=new_file, help="the picture (default: TRACE with .png)")
    plot.add_argument("--film", type=new_file, metavar="FILE", help="also a film: FILE.gif, or FILE.mp4 with ffmpeg")
    plot.add_argument("--frames", type=above(2, int, inclusive=True), default=100, help="the film's frames")
    plot.add_argument(
        "--dpi",
        type=above(20, int, inclusive=True, most=MAX_DPI),
        default=120,
        help="the picture's dots per inch",
    )
    plot.set_defaults(func=cmd_plot)


def cmd_plot(args: argparse.Namespace) -> int:
    from dashboard.plot import film, picture, read
    from dashboard.replay import TraceError

    try:
        run = read(args.trace)
        made = [picture(run, args.out or str(Path(args.trace).with_suffix(".png")), dpi=args.dpi)]
        if args.film:
            made.append(film(run, args.film, frames=args.frames))
    except (TraceError, ValueError) as exc:
        print(f"forage plot: {exc}", file=sys.stderr)
        return 2
    print(f"forage plot: {', '.join(map(str, made))} ({run.frames} telemetry frames of {run.times[-1]:,.0f} s)")
    if run.cut_off:
        print(f"forage plot: {args.trace}: cut off after t = {run.times[-1]:,.0f} s ({CUT_OFF.format(run.cut_off)})")
        return 1
    return 0


def add_series_command(sub) -> None:
    series = sub.add_parser("series", help="a trace's time series as Parquet: one row per robot and frame")
    series.add_argument("trace", help="a trace of forage up --trace")
    series.add_argument("--out", type=new_file, help="the Parquet file (default: TRACE with .parquet)")
    series.add_argument(
        "--every", type=above(0, inclusive=True), default=1.0, metavar="S", help="at most a frame per S simulated s"
    )
    series.set_defaults(func=cmd_series)


def cmd_series(args: argparse.Namespace) -> int:
    from dashboard.replay import TraceError
    from dashboard.series import robot_series

    cut: list[int] = []
    try:
        frame = robot_series(args.trace, args.every, cut)
    except (TraceError, ValueError) as exc:
        print(f"forage series: {exc}", file=sys.stderr)
        return 2
    out = args.out or str(Path(args.trace).with_suffix(".parquet"))
    frame.to_parquet(out, index=False)
    robots, end = frame["robot"].nunique(), frame["time_s"].max()
    print(f"forage series: {out}: {len(frame):,} rows, {robots} robots, to t = {end:,.0f} s")
    if cut:
        print(f"forage series: {args.trace}: cut off after t = {end:,.0f} s ({CUT_OFF.format(cut[0])})")
        return 1
    return 0


def add_echo_command(sub) -> None:
    echo = sub.add_parser("echo", help="print, decoded, the keys an observer may read in a running deployment")
    echo.add_argument("--run-dir", metavar="DIR", required=True, help="the run's directory (forage up prints it)")
    echo.add_argument("--key", default="all", help="telemetry, grid, procs or all (an observer may read nothing else)")
    echo.add_argument("--json", action="store_true", help="each message whole, as a JSON line")
    echo.add_argument("--count", type=above(1, int, inclusive=True), help="stop after this many messages")
    echo.set_defaults(func=cmd_echo)


def cmd_echo(args: argparse.Namespace) -> int:
    import zenoh

    from dashboard.echo import READABLE, echo
    from deploy.run_dirs import ConnectError, check_credentials_file, read_connect
    from protocol.security import CredentialsError, read_credentials
    from protocol.session import config

    if args.key not in (*READABLE, "all"):
        print(f"forage echo: an observer may read {', '.join(READABLE)} only, not {args.key!r}", file=sys.stderr)
        return 2
    try:
        info = read_connect(Path(args.run_dir) / "connect.json")
        if info.get("credentials"):
            check_credentials_file(Path(info["credentials"]))
        creds = read_credentials(info["credentials"]) if info.get("credentials") else None
    except (ConnectError, CredentialsError) as exc:
        print(f"forage echo: {exc}", file=sys.stderr)
        return 2
    if (Path(args.run_dir) / "record.json").exists():
        print(f"forage echo: run {info['run']} has finished; its record: {args.run_dir}/record.json", file=sys.stderr)
        return 1
    session = None
    for _ in range(10):  # a run just started may not listen yet
        try:
            session = zenoh.open(config("client", connect=[info["endpoint"]], auth=creds))
            break
        except zenoh.ZError:
            time.sleep(0.5)
    if session is None:
        print(f"forage echo: cannot connect to {info['endpoint']}: is the run still going?", file=sys.stderr)
        return 1
    with session:
        try:
            echo(session, info["run"], args.key, args.json, args.count, out=lambda line: print(line, flush=True))
        except KeyboardInterrupt:
            return 130
    return 0
