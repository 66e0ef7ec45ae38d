"""`forage echo`: the keys an observer may read, decoded, as JSON lines or one line each.

It subscribes as the run's observer to telemetry, grid and process tables (or one of
them), checks each message through the codec as the dashboard does, and prints it:
``--json`` the whole message a line, otherwise a short summary. A message that fails
its checks is printed as its rejection reason, never as its content.
"""

from __future__ import annotations

import json
import queue
import time
from typing import Any

from dashboard.state import ROBOT_FIELDS
from protocol import codec
from protocol.keys import Keys

READABLE = ("telemetry", "grid", "procs")  # what an observer may read (docs/protocol.md)


def keys_of(run: str, which: str) -> dict[str, str]:
    """kind -> key expression, for ``which`` (a kind or ``all``)."""
    keys = Keys(run)
    every = {"telemetry": keys.telemetry, "grid": keys.grid, "procs": keys.procs_all}
    return every if which == "all" else {which: every[which]}


def summary(kind: str, msg: dict[str, Any]) -> str:
    if kind == "telemetry":
        return (
            f"t = {msg['time_s']:,.1f} s  delivered {msg['delivered']}/{msg['total']}  "
            f"{len(msg['robots'])} robots  {len(msg['events'])} events" + ("  DONE" if msg["done"] else "")
        )
    if kind == "grid":
        visits = msg["visits"]
        return f"{msg['n']}x{msg['n']} grid  {sum(visits)} visits  {len(msg['waypoints'])} waypoints"
    procs = msg.get("procs", msg)
    return f"{len(procs.get('robots', {}))} robot processes"


def named(kind: str, msg: dict[str, Any]) -> dict[str, Any]:
    """A message for JSON: telemetry's robot rows (positional on the wire) as maps of
    their fields, so that a reader need not know the row's order."""
    if kind != "telemetry":
        return msg
    return {**msg, "robots": [dict(zip(ROBOT_FIELDS, row)) for row in msg["robots"]]}


def echo(session, run: str, which: str, as_json: bool, count: int | None, out=print) -> int:
    """Print messages until ``count`` have come (or for ever); the number printed."""
    inbox: queue.Queue = queue.Queue(maxsize=1000)
    subs = []
    for kind, key in keys_of(run, which).items():

        def callback(sample, kind=kind) -> None:
            try:
                inbox.put_nowait((kind, str(sample.key_expr), sample.payload.to_bytes()))
            except queue.Full:
                pass

        subs.append(session.declare_subscriber(key, callback))
    n = 0
    try:
        while count is None or n < count:
            try:
                kind, key, payload = inbox.get(timeout=0.5)
            except queue.Empty:
                continue
            try:
                msg = codec.decode(kind, payload)
            except codec.ProtocolError as exc:
                out(json.dumps({"key": key, "rejected": exc.reason}) if as_json else f"{key}  rejected: {exc.reason}")
                continue
            stamp = round(time.time(), 3)
            out(
                json.dumps({"key": key, "at": stamp, "message": named(kind, msg)})
                if as_json
                else f"{key}  {summary(kind, msg)}"
            )
            n += 1
    finally:
        for s in subs:
            s.undeclare()
    return n
