"""python -m central_server: the server node (a Zenoh client of the run's router)."""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys

from protocol.keys import Keys
from protocol.scenario import scenario_from_mapping
from protocol.session import add_session_options, open_session, watch_parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m central_server", description=__doc__)
    ap.add_argument("--run", required=True)
    ap.add_argument("--scenario-json", required=True, metavar="FILE")
    ap.add_argument("--db", required=True, help="SQLite file (WAL); reused after a restart")
    ap.add_argument("--clock", choices=("lockstep", "paced"), default="lockstep")
    ap.add_argument("--result", metavar="FILE", help="write the server's counters here at exit")
    add_session_options(ap)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="server: %(message)s")
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    watch_parent()
    with open(args.scenario_json) as f:
        scenario = scenario_from_mapping(json.load(f))
    from central_server.node import ServerNode
    from experiments.record import write_json

    session = open_session(args)
    node = None
    try:
        node = ServerNode(session, Keys(args.run), scenario, args.db, args.clock)
        node.serve()
        return 0
    finally:
        if node is not None:
            write_json(args.result, {"counters": node.counters, "audit": node.core.audit(),
                                     "stored": list(node.store.totals())})
            node.close()
        session.close()


if __name__ == "__main__":
    sys.exit(main())
