"""python -m central_server: the server node (a Zenoh client of the run's router)."""

from __future__ import annotations

import argparse

from protocol.keys import Keys
from protocol.process import exit_now
from protocol.session import add_node_options, add_session_options, open_session, start_node
from protocol.timing import WORLD_GRACE_S, Clock


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m central_server", description=__doc__)
    add_node_options(ap)
    ap.add_argument("--db", required=True, help="SQLite file (WAL); reused after a restart")
    ap.add_argument("--clock", type=Clock, choices=list(Clock), default=Clock.LOCKSTEP)
    ap.add_argument("--result", metavar="FILE", help="write the server's counters here at exit")
    ap.add_argument(
        "--frames-by-sim-time",
        action="store_true",
        help="lockstep: telemetry (world) and the grid (server) each simulated second, for a trace",
    )
    ap.add_argument("--world-grace", type=float, default=WORLD_GRACE_S, help="seconds to outlive an unreachable world")
    add_session_options(ap)
    args = ap.parse_args(argv)
    scenario = start_node(args, "server")
    from central_server.node import ServerNode
    from protocol.record import write_json

    session = open_session(args)
    node = None
    try:
        node = ServerNode(
            session, Keys(args.run), scenario, args.db, args.clock, args.world_grace, args.frames_by_sim_time
        )
        node.serve()
        return 0
    finally:
        if node is not None:
            write_json(
                args.result,
                {"counters": node.counters, "audit": node.core.audit(), "stored": list(node.store.totals())},
            )
            node.close()
        session.close()


if __name__ == "__main__":
    exit_now(main)
