"""A run as data: a trace of `forage up --trace` as time series, one row per robot and frame.

``messages(path)`` yields a trace's decoded messages (telemetry, grid, processes) with
the seconds since the recording started; ``robot_series(path)`` is one row per robot
per telemetry frame (simulated time, position, heading, state, carrying, alive, trips,
queue, deliveries so far, the world's counters); ``forage series TRACE`` writes it as
Parquet, for ``pandas.read_parquet``.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pandas as pd

from dashboard.replay import frames
from dashboard.state import ROBOT_FIELDS
from protocol import codec

KINDS = ("telemetry", "grid", "procs")


def messages(path: str, cut_off: list | None = None) -> Iterator[tuple[float, str, dict[str, Any]]]:
    """(seconds since the recording started, kind, message) of each frame, decoded and
    checked through the codec; a frame that fails its checks is skipped. A trace cut
    short gives its whole frames and, in ``cut_off``, the bytes left over."""
    for at, kind, payload in frames(path, cut_off):
        if kind in KINDS:
            try:
                yield at, kind, codec.decode(kind, payload)
            except codec.ProtocolError:
                continue


def robot_series(path: str, every_s: float = 0.0, cut_off: list | None = None) -> pd.DataFrame:
    """One row per robot per telemetry frame (at most one frame per ``every_s`` simulated
    seconds, and the last), in simulated time; ``cut_off`` as for ``messages``."""
    rows, last = [], None
    for _, kind, msg in messages(path, cut_off):
        if kind != "telemetry":
            continue
        if last is not None and msg["time_s"] - last < every_s and not msg["done"]:
            continue
        last = msg["time_s"]
        counters = msg["counters"]
        for rid, r in enumerate(msg["robots"]):
            row = dict(zip(ROBOT_FIELDS, r))
            row.pop("heard")
            rows.append(
                {
                    "time_s": msg["time_s"],
                    "tick": msg["tick"],
                    "robot": rid,
                    **row,
                    "delivered": msg["delivered"],
                    "total": msg["total"],
                    "stalls": counters.get("stalls", 0),
                    "wakes": counters.get("wakes", 0),
                }
            )
    if not rows:
        raise ValueError(f"{path}: the trace holds no telemetry")
    return pd.DataFrame(rows)
