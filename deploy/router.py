"""python -m deploy.router: the Zenoh router of a host that does not run the world.

Its host's processes log in to it over a Unix socket and it enforces their access
rules (``--users``, ``--acl``); it links to the world's router over mutual TLS
(``--tls``) and logs in there as the host (``$FORAGE_AUTH``). It holds no state of
the run: killed and started again, its clients reconnect.
"""

from __future__ import annotations

import argparse
import threading

from protocol.process import exit_now
from protocol.session import add_session_options, open_session, start_logging, watch_parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m deploy.router", description=__doc__)
    ap.add_argument("--run", required=True, help="the run it serves (in its command line, to be found by it)")
    add_session_options(ap)
    args = ap.parse_args(argv)
    args.mode = "router"
    start_logging("router")
    watch_parent()
    session = open_session(args)
    try:
        threading.Event().wait()  # until SIGTERM unwinds us
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    exit_now(main)
