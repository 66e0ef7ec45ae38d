"""python -m world: the world node (by default the run's Zenoh router)."""

from __future__ import annotations

import argparse
import json
import sys

from protocol.keys import Keys
from protocol.process import SIGTERM_EXIT, exit_now
from protocol.session import add_node_options, add_session_options, open_session, start_node
from protocol.timing import LOCKSTEP_DEADLINE_S, WORLD_STARTUP_S, Clock


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m world", description=__doc__)
    add_node_options(ap)
    ap.add_argument("--clock", type=Clock, choices=list(Clock), default=Clock.LOCKSTEP)
    ap.add_argument("--speed", type=float, default=1.0, help="paced: K x real time")
    ap.add_argument(
        "--deadline", type=float, default=LOCKSTEP_DEADLINE_S, help="lockstep: wall seconds to wait for a woken brain"
    )
    ap.add_argument("--startup", type=float, default=WORLD_STARTUP_S)
    ap.add_argument("--result", metavar="FILE", help="write the run record here")
    ap.add_argument("--progress", metavar="FILE", help="keep tick and simulated time here")
    ap.add_argument(
        "--frames-by-sim-time",
        action="store_true",
        help="lockstep: telemetry (world) and the grid (server) each simulated second, for a trace",
    )
    ap.add_argument(
        "--controller-json", metavar="FILE", help="what the record says of the controller (the launcher resolved it)"
    )
    add_session_options(ap)
    args = ap.parse_args(argv)
    scenario = start_node(args, "world")
    from protocol.record import write_json
    from protocol.security import access_control, identities
    from world.node import WorldNode

    # with the run's credentials dictionary the router lets each identity do only what
    # its role needs (protocol/security.py); without it (--insecure) anyone may do anything.
    # A host's launcher gives the rules of a multi-host run as a file (--acl)
    keys = Keys(args.run)
    acl = None
    if args.users and not args.acl:  # one machine: every identity is this router's user
        acl = access_control(keys.prefix, identities(scenario.robots))
    session = open_session(args, acl=acl)
    node = None
    controller = {}
    if args.controller_json:
        with open(args.controller_json) as f:
            controller = json.load(f)
    try:
        node = WorldNode(
            session,
            keys,
            scenario,
            args.clock,
            args.speed,
            args.deadline,
            args.startup,
            progress_path=args.progress,
            controller=controller,
            frames_by_sim_time=args.frames_by_sim_time,
        )
        record = node.run()
        write_json(args.result, record)
        return SIGTERM_EXIT if record.get("interrupted") else 0
    except TimeoutError as exc:
        print(f"world: {exc}", file=sys.stderr)
        return 3
    finally:
        if node is not None:
            node.close()
        session.close()


if __name__ == "__main__":
    exit_now(main)
