"""``forage dash``, ``forage replay`` and ``forage echo``: watching a run, live or recorded."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from dashboard.state import REPLAY_SPEED
from forage.options import above, endpoint
from forage.trace_commands import CUT_OFF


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
