"""The one builder of Zenoh configurations (the only protocol module importing zenoh).

Defaults for one machine: the world is the router, listening on a loopback port
chosen per run; every other node is a client connecting to it; multicast
scouting is off and the liveliness lease is short, so a frozen process is seen
dead within about a second. Across machines the same nodes take the endpoints
of a deployment file.
"""

from __future__ import annotations

import argparse
import json
import socket
import time

import zenoh

from protocol.security import MAX_MESSAGE_BYTES, Credentials, own_credentials, size_filters
from protocol.timing import LEASE_MS


def free_port() -> int:
    """A loopback TCP port that is free now (one per run, so parallel runs never collide)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def config(
    mode: str,
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    lease_ms: int = LEASE_MS,
    auth: Credentials | None = None,
    users_file: str | None = None,
    acl: dict | None = None,
    tls: dict | None = None,
) -> zenoh.Config:
    """A session's configuration. ``auth``: this process's identity; ``users_file`` (a
    router): the dictionary every client's credentials are checked against; ``acl``:
    the router's access rules (protocol.security.access_control); ``tls``: the
    ``transport/link/tls`` section of a router that links to other hosts (deploy.certs)."""
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    if listen:
        c.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        c.insert_json5("connect/endpoints", json.dumps(connect))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("transport/link/tx/lease", json.dumps(lease_ms))
    # our messages are small and some cross machines; shared memory's watchdog woke every
    # client 20 times a second (1 ms of CPU a second each: a quarter core at 256 robots)
    c.insert_json5("transport/shared_memory/enabled", "false")
    # limits below Python: a larger message is dropped before it is assembled in memory
    # (a 50 MiB put raised a router's RSS by 97 MiB without it), and each key is held to
    # the codec's cap for its kind before any callback runs
    c.insert_json5("transport/link/rx/max_message_size", json.dumps(MAX_MESSAGE_BYTES))
    c.insert_json5("low_pass_filter", json.dumps(size_filters("swarm/*")))
    if auth is not None or users_file:
        usrpwd = {"dictionary_file": users_file} if users_file else {}
        if auth is not None:
            usrpwd.update(user=auth.user, password=auth.password)
        c.insert_json5("transport/auth/usrpwd", json.dumps(usrpwd))
    if acl is not None:
        c.insert_json5("access_control", json.dumps(acl))
    if tls is not None:
        c.insert_json5("transport/link/tls", json.dumps(tls))
    return c


def add_session_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("zenoh")
    g.add_argument("--mode", choices=("client", "peer", "router"), default="client")
    g.add_argument(
        "--connect", action="append", default=[], metavar="ENDPOINT", help="e.g. tcp/127.0.0.1:7447 (repeatable)"
    )
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    g.add_argument("--lease-ms", type=int, default=LEASE_MS)
    g.add_argument(
        "--users",
        metavar="FILE",
        help="router: the run's credentials dictionary (clients must log in); "
        "a process's own credentials come from $FORAGE_AUTH, never argv",
    )
    g.add_argument("--acl", metavar="FILE", help="router: its access rules (JSON, written by the launcher)")
    g.add_argument("--tls", metavar="FILE", help="router: its TLS section (JSON, written by the launcher)")


def open_session(args: argparse.Namespace, retry_s: float = 120.0, acl: dict | None = None) -> zenoh.Session:
    """Open a session as this process's identity ($FORAGE_AUTH); a client retries while
    its router is not up yet, or too busy to answer: 258 processes starting at once on
    two cores kept one out for over 10 s."""
    zenoh.init_log_from_env_or("error")
    deadline = time.monotonic() + retry_s
    cfg = config(
        args.mode,
        args.listen,
        args.connect,
        args.lease_ms,
        auth=own_credentials(),
        users_file=getattr(args, "users", None),
        acl=acl if acl is not None else _json_file(getattr(args, "acl", None)),
        tls=_json_file(getattr(args, "tls", None)),
    )
    while True:
        try:
            return zenoh.open(cfg)
        except zenoh.ZError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def _json_file(path: str | None) -> dict | None:
    if not path:
        return None
    with open(path) as f:
        return json.load(f)


def watch_parent() -> None:
    """Exit (SIGTERM to ourselves) when the launcher that started us is gone: the kernel
    tells us on Linux; elsewhere a thread looks twice a second (256 robots polling cost
    512 thread wake-ups a second between them)."""
    import os
    import signal
    import threading

    parent = os.environ.get("FORAGE_PARENT_PID")
    if not parent:
        return
    if _die_with_parent(signal.SIGTERM):
        if os.getppid() != int(parent):  # it died before we asked
            os.kill(os.getpid(), signal.SIGTERM)
        return

    def watch() -> None:
        while os.getppid() == int(parent):
            time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _die_with_parent(sig: int) -> bool:
    """prctl(PR_SET_PDEATHSIG): the kernel sends ``sig`` when our parent exits."""
    import ctypes
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(1, sig, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def congestion(clock) -> zenoh.CongestionControl:
    """How a wake or an answer meets a full transmit queue. Lockstep blocks: its record
    must not depend on the machine's load, and a dropped wake would stall its robot for
    good. Paced drops, as a congested radio would, rather than hold the world's clock
    behind one slow link."""
    return zenoh.CongestionControl.BLOCK if clock == "lockstep" else zenoh.CongestionControl.DROP


def undeclare(*entities) -> None:
    """Undeclare subscribers, publishers, queryables, tokens; one already gone with its
    session (or never declared: None) is skipped."""
    for ent in entities:
        if ent is None:
            continue
        try:
            ent.undeclare()
        except Exception:  # zenoh raises ZError for an entity of a closed session
            pass


def direct(fn, drop=None):
    """A handler that runs ``fn`` on the zenoh thread that received the message, not on an
    extra Python thread (zenoh-python's default): one thread hand-over less per message.
    ``fn`` must be short. ``drop`` runs when the entity ends (for a get: after its last
    reply or its timeout; with no route at all, inside ``get`` itself)."""
    return zenoh.handlers.Callback(fn, drop, indirect=False)


def counting_memory_errors(counters, fn):
    """A callback whose MemoryError (a payload too big to copy, say) is counted in
    ``counters["memory_errors"]`` and dropped, not raised into Zenoh's thread."""

    def callback(sample) -> None:
        try:
            fn(sample)
        except MemoryError:
            counters["memory_errors"] = counters.get("memory_errors", 0) + 1

    return callback


def add_node_options(parser: argparse.ArgumentParser) -> None:
    """The options every node takes: its run and its scenario."""
    parser.add_argument("--run", required=True)
    parser.add_argument("--scenario-json", required=True, metavar="FILE")


def start_logging(name: str) -> None:
    """Log lines that name the process, and a SIGTERM that unwinds (so sessions close)."""
    import logging

    from protocol.process import exit_on_sigterm

    logging.basicConfig(level=logging.WARNING, format=f"{name}: %(message)s")
    exit_on_sigterm()


def start_node(args: argparse.Namespace, name: str):
    """What every node does first: log format, a SIGTERM that unwinds (so sessions close),
    exit with the launcher, and the scenario it runs."""
    from protocol.scenario import scenario_from_mapping

    start_logging(name)
    watch_parent()
    with open(args.scenario_json) as f:
        return scenario_from_mapping(json.load(f))
