"""``forage up``: a local multi-process deployment (world, server, N robots) over Zenoh."""

from __future__ import annotations

import argparse
import json
import sys
import time

from deploy.launcher import Launcher, run_deployment


def add_up_options(up: argparse.ArgumentParser) -> None:
    up.add_argument("--clock", choices=("lockstep", "paced"), default="lockstep")
    up.add_argument("--speed", type=float, default=1.0, help="paced: K x real time")
    up.add_argument("--deadline", type=float, default=2.0,
                    help="lockstep: wall seconds a woken brain may take before it is stalled")
    up.add_argument("--restart", action="store_true", help="restart crashed robots")
    up.add_argument("--mem-mib", type=int, default=None, help="each robot's RLIMIT_DATA cap")
    up.add_argument("--run-dir", help="where logs, the SQLite store and results go")
    up.add_argument("--deploy", metavar="FILE",
                    help="deployment file: hosts (or network namespaces) and endpoints")
    up.add_argument("--no-dash", action="store_true", help="print progress lines instead")
    up.add_argument("--json", action="store_true", help="print exactly one JSON run record")


def add_up_command(sub, add_scenario_options) -> None:
    up = sub.add_parser("up", help="run a local multi-process deployment over Zenoh")
    add_scenario_options(up)
    add_up_options(up)
    up.set_defaults(func=cmd_up)


class Progress:
    """Progress lines on stderr from the world's telemetry (until the dashboard lands)."""

    def __init__(self, launcher: Launcher, quiet: bool):
        self.launcher = launcher
        self.quiet = quiet
        self.session = None
        self.latest = None
        self.last_print = 0.0

    def __call__(self, launcher: Launcher) -> None:
        if self.quiet:
            return
        if self.session is None:
            self._attach()
        now = time.monotonic()
        if self.latest is not None and now - self.last_print >= 2.0:
            t = self.latest
            alive = sum(1 for r in t["robots"] if r[5])
            print(f"t = {t['time_s']:7.0f} s  delivered {t['delivered']:3d}/{t['total']}  "
                  f"robots alive {alive}/{len(t['robots'])}  "
                  f"{t['time_s'] / max(t['wall_s'], 1e-9):6.0f}x real time", file=sys.stderr)
            self.last_print = now

    def _attach(self) -> None:
        import zenoh

        from protocol import codec
        from protocol.keys import Keys
        from protocol.session import config

        self.session = zenoh.open(config("client", connect=[self.launcher.endpoint]))

        def on_sample(sample) -> None:
            try:
                self.latest = codec.decode("telemetry", sample.payload.to_bytes())
            except codec.ProtocolError:
                pass

        self.sub = self.session.declare_subscriber(Keys(self.launcher.run).telemetry, on_sample)

    def close(self) -> None:
        if self.session is not None:
            self.session.close()


def cmd_up(args: argparse.Namespace) -> int:
    from experiments.cli import print_summary, scenario_from_args

    from deploy.deployment import DeploymentError, load_deployment

    scenario = scenario_from_args(args)
    try:
        deployment = load_deployment(args.deploy) if args.deploy else None
    except DeploymentError as exc:
        print(f"forage up: {exc}", file=sys.stderr)
        return 2
    launcher = Launcher(scenario, clock=args.clock, speed=args.speed, restart=args.restart,
                        run_dir=args.run_dir, mem_mib=args.mem_mib, deadline_s=args.deadline,
                        deployment=deployment)
    # the progress subscriber runs here, outside any namespace of a deployment
    progress = Progress(launcher, quiet=args.json or deployment is not None)
    try:
        record = run_deployment(launcher, on_tick=progress)
    except RuntimeError as exc:
        print(f"forage up: {exc}", file=sys.stderr)
        return 1
    finally:
        progress.close()
    if args.json:
        print(json.dumps(record))
    else:
        print_summary(record)
        print(f"logs, store and record: {launcher.dir}", file=sys.stderr)
    return 0


def main_up(argv: list[str]) -> int:
    from experiments.cli import build_parser

    args = build_parser().parse_args(["up", *argv])
    return args.func(args)
